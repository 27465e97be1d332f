//! The recording as one self-contained HTML page (the data embedded as JSON, and a 3-D
//! viewer drawn with three.js, inlined; no network), and the live page of `mmrl serve`. Both
//! draw with `scene.js`.

use super::body::{body_of, Body, RestSkeleton};
use crate::tasks::recording::Recording;

/// The viewer page; [`DATA_MARKER`] stands where the recording goes.
const TEMPLATE: &str = include_str!("viewer.html");
const DATA_MARKER: &str = "{\"recording\":null}";
/// The page of `mmrl serve`, which streams what it shows.
const LIVE: &str = include_str!("live.html");
/// The 3-D drawing both pages share, spliced in where [`SCENE_MARKER`] stands.
const SCENE: &str = include_str!("scene.js");
const SCENE_MARKER: &str = "/* scene.js */";
/// The head both pages share (layout, error handler), where [`HEAD_MARKER`] stands.
const HEAD: &str = include_str!("page_head.html");
const HEAD_MARKER: &str = "<!-- page_head.html -->";
/// Where three.js goes: a `<script>` of its own before the page's.
const THREE_MARKER: &str = "/* three.js */";

/// `page` with the shared head, three.js and the drawing spliced in (three.js last, so that
/// no marker is looked for in its text).
fn with_shared_parts(page: &str) -> String {
    let page = page
        .replacen(HEAD_MARKER, HEAD, 1)
        .replacen(SCENE_MARKER, SCENE, 1);
    match page.split_once(THREE_MARKER) {
        Some((before, after)) => [before, super::three::script(), after].concat(),
        None => page,
    }
}

/// The body drawn for `rec`'s skeleton.
pub fn body_of_recording(rec: &Recording) -> Body {
    body_of(&RestSkeleton {
        names: &rec.joints,
        parents: &rec.parents,
        offsets: &rec.offsets,
        hips: rec.hips,
    })
}

/// The page `mmrl serve` serves: the live viewer, which reads `/api/stream`.
pub fn live_page() -> String {
    with_shared_parts(LIVE)
}

/// The page showing `rec`.
pub fn to_html(rec: &Recording) -> String {
    let mut value = serde_json::to_value(rec).expect("a recording serializes");
    // The viewer draws joint positions; rotations would only double the page's size.
    if let Some(frames) = value["frames"].as_array_mut() {
        for frame in frames {
            if let Some(f) = frame.as_object_mut() {
                f.remove("rotations");
            }
        }
    }
    value["body"] = serde_json::to_value(body_of_recording(rec)).expect("a body serializes");
    let json = serde_json::json!({ "recording": value }).to_string();
    // Inside <script>, "</" could close the element (a joint named "</script>"); "<\/" is the
    // same JSON string.
    let json = json.replace("</", "<\\/");
    let (head, tail) = TEMPLATE
        .split_once(DATA_MARKER)
        .expect("the viewer template holds the data marker");
    [with_shared_parts(head), json, with_shared_parts(tail)].concat()
}
