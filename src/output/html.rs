//! The recording as one self-contained HTML page: the data embedded as JSON and a small
//! hand-written 3-D viewer on a `<canvas>` (no network, no libraries).

use crate::tasks::recording::Recording;

/// The viewer page; [`DATA_MARKER`] stands where the recording goes.
const TEMPLATE: &str = include_str!("viewer.html");
const DATA_MARKER: &str = "{\"recording\":null}";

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
    let json = serde_json::json!({ "recording": value }).to_string();
    // Inside <script>, "</" could close the element (a joint named "</script>"); "<\/" is the
    // same JSON string.
    let json = json.replace("</", "<\\/");
    let (head, tail) = TEMPLATE
        .split_once(DATA_MARKER)
        .expect("the viewer template holds the data marker");
    [head, &json, tail].concat()
}
