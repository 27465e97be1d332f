//! `mmrl serve`: the live simulation over HTTP, driven through its JSON API.

mod common;

use common::page;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A running `mmrl serve`, stopped when dropped.
struct Server {
    child: Child,
    address: String,
}

impl Server {
    fn start(args: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mmrl"))
            .arg("serve")
            .args(args)
            .args(["--port", "0"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // It prints the address it listens on: "... open http://127.0.0.1:PORT/ ...".
        let mut err = BufReader::new(child.stderr.take().unwrap());
        let mut line = String::new();
        err.read_line(&mut line).unwrap();
        let address = line
            .split("http://")
            .nth(1)
            .and_then(|rest| rest.split('/').next())
            .unwrap_or_else(|| panic!("no address in {line:?}"))
            .to_string();
        Server { child, address }
    }

    /// One request; the status and the body.
    fn request(&self, method: &str, path: &str, body: &str) -> (u16, String) {
        let mut s = TcpStream::connect(&self.address).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n\
             Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )
        .unwrap();
        let mut text = String::new();
        let _ = s.read_to_string(&mut text);
        let status = text
            .split(' ')
            .nth(1)
            .and_then(|c| c.parse().ok())
            .unwrap_or(0);
        let body = text
            .split_once("\r\n\r\n")
            .map_or("", |(_, b)| b)
            .to_string();
        (status, body)
    }

    fn state(&self) -> serde_json::Value {
        let (status, body) = self.request("GET", "/api/state", "");
        assert_eq!(status, 200, "{body}");
        serde_json::from_str(&body).unwrap()
    }

    /// Sets a goal and waits until the character stands within the success radius of it.
    fn reaches(&self, x: f32, z: f32, within: Duration) -> Duration {
        let reached_before = self.state()["goals_reached"].as_u64().unwrap();
        let (status, body) =
            self.request("POST", "/api/goal", &format!("{{\"x\": {x}, \"z\": {z}}}"));
        assert_eq!(status, 200, "{body}");
        let start = Instant::now();
        loop {
            let state = self.state();
            let root = &state["root"];
            let d =
                (root[0].as_f64().unwrap() - x as f64).hypot(root[1].as_f64().unwrap() - z as f64);
            if state["goals_reached"].as_u64().unwrap() > reached_before && d < 0.5 {
                return start.elapsed();
            }
            assert!(
                start.elapsed() < within,
                "not at ({x}, {z}) after {within:?}: {state}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn the_scripted_character_walks_to_goals_set_through_the_api() {
    let server = Server::start(&["--scripted", "--config", "configs/goal.toml"]);
    let state = server.state();
    assert_eq!(state["controller"], "scripted");
    assert_eq!(state["goal"], serde_json::Value::Null);
    let took = server.reaches(3.0, 2.0, Duration::from_secs(30));
    println!("reached (3, 2) in {took:?}");
    server.reaches(-1.0, -2.0, Duration::from_secs(30));
    // The policy cannot be chosen without one.
    let (status, body) = server.request("POST", "/api/controller", r#"{"controller": "policy"}"#);
    assert_eq!(status, 400, "{body}");
    assert!(body.contains("no policy"), "{body}");
    let (status, _) = server.request("POST", "/api/reset", "");
    assert_eq!(status, 200);
    assert_eq!(server.state()["goals_reached"], 0);
    // Ctrl-C stops it cleanly, a page watching or not: exit 0, at once.
    let mut watching = TcpStream::connect(&server.address).unwrap();
    write!(watching, "GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let mut first = [0u8; 12];
    watching.read_exact(&mut first).unwrap();
    assert_eq!(&first, b"HTTP/1.1 200");
    let mut server = server;
    let pid = server.child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let start = Instant::now();
    let status = loop {
        if let Some(status) = server.child.try_wait().unwrap() {
            break status;
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "still running 5 s after Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status}");
}

#[test]
fn the_shipped_goal_policy_walks_to_a_goal_set_through_the_api() {
    let server = Server::start(&["--checkpoint", "checkpoints/pretrained/goal"]);
    assert_eq!(server.state()["controller"], "policy");
    let took = server.reaches(-3.0, 4.0, Duration::from_secs(30));
    println!("the policy reached (-3, 4) in {took:?}");
}

#[test]
fn bad_requests_get_json_errors_and_the_server_carries_on() {
    let server = Server::start(&["--scripted", "--config", "configs/obstacles.toml"]);
    for (method, path, body, status, says) in [
        ("POST", "/api/goal", "{\"x\": 1", 400, "error"),
        (
            "POST",
            "/api/goal",
            "{\"x\": \"a\", \"z\": 1}",
            400,
            "error",
        ),
        (
            "POST",
            "/api/goal",
            "{\"x\": 1e999, \"z\": 1}",
            400,
            "error",
        ),
        (
            "POST",
            "/api/goal",
            "{\"x\": 5e5, \"z\": 0}",
            400,
            "within 100000 m",
        ),
        (
            "POST",
            "/api/controller",
            "{\"controller\": \"joystick\"}",
            400,
            "error",
        ),
        ("GET", "/no/such/route", "", 404, "no such route"),
    ] {
        let (got, text) = server.request(method, path, body);
        assert_eq!(got, status, "{method} {path} {body}: {text}");
        let json: serde_json::Value =
            serde_json::from_str(&text).unwrap_or_else(|_| panic!("{text}"));
        assert!(
            json["error"]
                .as_str()
                .is_some_and(|e| e.contains(says) || says == "error"),
            "{text}"
        );
    }
    let huge = format!(
        "{{\"x\": 1, \"z\": 1, \"pad\": \"{}\"}}",
        "a".repeat(100_000)
    );
    let (got, _) = server.request("POST", "/api/goal", &huge);
    assert_eq!(got, 413);
    // Pages up to the cap may watch; one more is told why not.
    let before = server.state()["time_s"].as_f64().unwrap();
    let streams: Vec<TcpStream> = (0..16)
        .map(|_| {
            let mut s = TcpStream::connect(&server.address).unwrap();
            write!(s, "GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
            s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
            let mut first = [0u8; 12];
            s.read_exact(&mut first).unwrap();
            assert_eq!(&first, b"HTTP/1.1 200");
            s
        })
        .collect();
    let (got, text) = server.request("GET", "/api/stream", "");
    assert_eq!(got, 503, "{text}");
    assert!(text.contains("pages are watching already"), "{text}");
    drop(streams);
    // Closed pages free their places, and the simulation went on meanwhile.
    std::thread::sleep(Duration::from_millis(500));
    let mut s = TcpStream::connect(&server.address).unwrap();
    write!(s, "GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let mut first = [0u8; 12];
    s.read_exact(&mut first).unwrap();
    assert_eq!(&first, b"HTTP/1.1 200");
    // 16 pages that never read did not stop it: 0.5 s of waiting above alone.
    let after = server.state()["time_s"].as_f64().unwrap();
    assert!(after > before + 0.3, "{before} s, then {after} s");
}

/// Runs `script` (in tests/browser/) in headless Chromium against `server` with `args`
/// after the page's address (and a screenshot path from `MMRL_SCREENSHOT`); its JSON report.
/// `None`, with the reason printed, where Chromium or playwright-core is missing.
fn in_the_browser(server: &Server, script: &str, args: &[&str]) -> Option<serde_json::Value> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    let playwright = root.join("tests/browser/node_modules/playwright-core");
    if !std::path::Path::new(&chromium).is_file() || !playwright.is_dir() {
        println!(
            "skipping the page check: needs {chromium} (apt-get install chromium) and \
             tests/browser/node_modules (npm ci --prefix tests/browser)"
        );
        return None;
    }
    let url = format!("http://{}/", server.address);
    let screenshot = std::env::var("MMRL_SCREENSHOT").unwrap_or_default();
    let out = Command::new("node")
        .arg(root.join("tests/browser").join(script))
        .arg(&url)
        .args(args)
        .arg(&screenshot)
        .env("CHROMIUM", &chromium)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let report = String::from_utf8_lossy(&out.stdout);
    println!("{report}");
    Some(serde_json::from_str(report.trim()).unwrap())
}

#[test]
fn a_click_on_the_page_sends_the_character_there() {
    let server = Server::start(&["--checkpoint", "checkpoints/pretrained/goal"]);
    let Some(report) = in_the_browser(&server, "click_goal.mjs", &["2.5", "3"]) else {
        return;
    };
    let state = server.state();
    assert_eq!(state["goals_reached"], 1, "{state}");
    assert!(report["reached_ms"].as_f64().unwrap() > 0.0);
}

#[test]
fn paths_set_through_the_api_are_checked_and_followed() {
    let server = Server::start(&["--scripted", "--config", "configs/path.toml"]);
    let state = server.state();
    assert_eq!(state["path"]["version"], 0, "{state}");
    assert_eq!(
        state["path"]["following"], false,
        "no path until one is drawn"
    );
    let many: Vec<String> = (0..10_001)
        .map(|k| format!("[0, {}]", k as f32 * 0.001))
        .collect();
    let too_many = format!("{{\"points\": [{}], \"speed\": 1.3}}", many.join(","));
    for (body, says) in [
        (r#"{"points": [[0, 1]], "speed": 1.3}"#, "at least 2 points"),
        (
            r#"{"points": [[0, 1], [1e999, 2]], "speed": 1.3}"#,
            "number out of range",
        ),
        (
            r#"{"points": [[0, 1], [0, 2e5]], "speed": 1.3}"#,
            "beyond the coordinates' limit",
        ),
        (r#"{"points": [[0, 1], [0, 5]], "speed": 0}"#, "speed"),
        (r#"{"points": [[0, 1], [0, 5]]}"#, "speed"),
        (too_many.as_str(), "more than 10000"),
    ] {
        let (status, text) = server.request("POST", "/api/path", body);
        assert_eq!(status, 400, "{}: {text}", &body[..body.len().min(60)]);
        assert!(text.contains(says), "{text}");
    }
    // A good one: an L from beside the character, walked at 1.3 m/s by the corner query.
    let (status, text) = server.request(
        "POST",
        "/api/path",
        r#"{"points": [[0, 0.5], [0, 4], [3, 4]], "speed": 1.3}"#,
    );
    assert_eq!(status, 200, "{text}");
    let (status, text) = server.request("GET", "/api/path", "");
    assert_eq!(status, 200);
    let path: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(path["version"], 1);
    assert!(path["points"].as_array().unwrap().len() > 60, "{text}");
    let start = Instant::now();
    let state = loop {
        let state = server.state();
        if state["path"]["following"] == false {
            break state;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "{state}");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(state["goals_reached"], 1, "{state}");
    let mean = state["path"]["mean_deviation_m"].as_f64().unwrap();
    assert!(mean < 0.3, "{state}");
    // The goal task has no path to follow.
    let goal = Server::start(&["--scripted", "--config", "configs/goal.toml"]);
    let (status, text) = goal.request(
        "POST",
        "/api/path",
        r#"{"points": [[0, 1], [0, 5]], "speed": 1}"#,
    );
    assert_eq!(status, 400, "{text}");
    assert!(text.contains("follows no path"), "{text}");
    assert_eq!(goal.state().get("path"), None);
}

#[test]
fn a_path_drawn_on_the_page_is_followed() {
    let server = Server::start(&["--checkpoint", "checkpoints/pretrained/path"]);
    let Some(report) = in_the_browser(&server, "draw_path.mjs", &["0,1;0,5;4,7;6,3"]) else {
        return;
    };
    // The stroke reached the server as drawn (its end within 5 cm of the point meant), and
    // the policy followed it to the end, near it all the way.
    assert!(report["end_error_m"].as_f64().unwrap() < 0.05, "{report}");
    assert_eq!(report["goals_reached"], 1, "{report}");
    assert!(
        report["mean_deviation_m"].as_f64().unwrap() < 0.2,
        "{report}"
    );
    assert!(
        report["max_deviation_m"].as_f64().unwrap() < 0.8,
        "{report}"
    );
}

#[test]
fn the_live_page_draws_the_lit_body_and_the_boxes() {
    if let Err(why) = page::browser() {
        println!("skipping: {why}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (config, body_check) in [
        ("configs/goal.toml", true),
        ("configs/obstacles.toml", false),
    ] {
        let server = Server::start(&["--scripted", "--config", config]);
        let url = format!("http://{}/#shadows=1", server.address);
        let shot = dir.path().join("live.png");
        let report = page::run_script("look.mjs", &[&url, shot.to_str().unwrap(), "3", "960x640"]);
        assert_eq!(
            report["requests_elsewhere"],
            serde_json::json!([]),
            "{report}"
        );
        assert_eq!(report["shadows"], true, "{report}");
        assert!(report["fps"].as_f64().unwrap() > 0.0, "{report}");
        if body_check {
            // Followed, the character stands mid-picture: the body fills the square around
            // its hips, and the dark ground elsewhere is unlit.
            let at = report["character_pixel"].as_array().unwrap();
            let at = [at[0].as_f64().unwrap(), at[1].as_f64().unwrap()];
            let (near, all) = page::lit_share(&shot, at, 6);
            println!(
                "{config}: {:.0}% lit at the hips, {:.1}% in all",
                near * 100.0,
                all * 100.0
            );
            // The pelvis fills about half the square; on a loaded machine the screenshot
            // is a frame or two later than the hips it is checked around (0.39 measured
            // with a second build running), so 0.3: an undrawn body leaves none lit.
            assert!(
                near > 0.3,
                "only {near} of the pixels at the hips are the body"
            );
            assert!(all < 0.1, "{all} of the picture is lit");
        }
    }
}
