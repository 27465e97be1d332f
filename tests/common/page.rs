//! The pages of mmrl in headless Chromium, through the node scripts of `tests/browser/`, and
//! what their screenshots show.

use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Chromium and the node modules the scripts need, or why they cannot run.
pub fn browser() -> Result<PathBuf, String> {
    let chromium = PathBuf::from(std::env::var("CHROMIUM").unwrap_or("/usr/bin/chromium".into()));
    if !chromium.is_file() {
        return Err(format!(
            "{} not found (apt-get install chromium)",
            chromium.display()
        ));
    }
    node_modules()?;
    Ok(chromium)
}

/// The node modules of `tests/browser/`, or why they are missing.
pub fn node_modules() -> Result<PathBuf, String> {
    let modules = Path::new(ROOT).join("tests/browser/node_modules");
    for package in ["playwright-core", "three", "gltf-validator"] {
        if !modules.join(package).is_dir() {
            return Err(format!(
                "tests/browser/node_modules/{package} not found (npm ci --prefix tests/browser)"
            ));
        }
    }
    Ok(modules)
}

/// Runs `tests/browser/SCRIPT ARGS...` with node; its one-line JSON report. Panics, with
/// what the script printed, when it fails.
pub fn run_script(script: &str, args: &[&str]) -> serde_json::Value {
    let chromium = std::env::var("CHROMIUM").unwrap_or("/usr/bin/chromium".into());
    let out = Command::new("node")
        .arg(Path::new(ROOT).join("tests/browser").join(script))
        .args(args)
        .env("CHROMIUM", chromium)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{script}: {err}");
    let report = String::from_utf8_lossy(&out.stdout);
    println!("{script}: {report}");
    serde_json::from_str(report.trim()).unwrap_or_else(|e| panic!("{script}: {e}: {report}"))
}

/// RGB pixels of a PNG (any 8-bit colour type our writer or Chromium produce).
pub fn decode_png(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut decoder = png::Decoder::new(file);
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels = buf[..info.line_size * info.height as usize]
        .chunks_exact(channels)
        .map(|p| match channels {
            1 | 2 => [p[0]; 3],
            _ => [p[0], p[1], p[2]],
        })
        .collect();
    (info.width, info.height, pixels)
}

/// Whether a pixel is as bright as the lit body (light grey, blue or orange) and nothing on
/// the dark ground but the few overlays is.
fn lit(p: &[u8; 3]) -> bool {
    p.iter().copied().max().unwrap() > 110
}

/// The share of lit pixels in the square `half` pixels either side of `at`, and in the
/// whole picture.
pub fn lit_share(shot: &Path, at: [f64; 2], half: i64) -> (f64, f64) {
    let (w, h, pixels) = decode_png(shot);
    let (cx, cy) = (at[0].round() as i64, at[1].round() as i64);
    let mut near = (0, 0);
    for y in (cy - half).max(0)..(cy + half + 1).min(h as i64) {
        for x in (cx - half).max(0)..(cx + half + 1).min(w as i64) {
            near.1 += 1;
            near.0 += lit(&pixels[(y * w as i64 + x) as usize]) as usize;
        }
    }
    let all = pixels.iter().filter(|p| lit(p)).count();
    (
        near.0 as f64 / near.1.max(1) as f64,
        all as f64 / pixels.len() as f64,
    )
}
