//! The BVH parser: a line-tracking tokenizer and a recursive reader of the hierarchy and
//! the motion block, with every error on its 1-based line.

use super::types::{Bvh, BvhError, BvhJoint, Channel};
use glam::Vec3;
use std::collections::HashSet;
use std::path::Path;

/// Parses BVH text; `file` only names the source in errors (see [`Bvh::parse`]).
pub(super) fn parse(text: &str, file: &Path) -> Result<Bvh, BvhError> {
    Parser {
        tokens: Tokens::new(text),
        file,
    }
    .parse(text.len())
}

/// Whitespace-separated tokens of a text, with the 1-based number of the current line.
struct Tokens<'a> {
    lines: std::str::Lines<'a>,
    /// Number of the line the last token came from (0 before the first).
    line: usize,
    /// The unread part of that line.
    rest: &'a str,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str) -> Self {
        Tokens {
            lines: text.lines(),
            line: 0,
            rest: "",
        }
    }

    /// The next token on the current line, if any.
    fn token_on_line(&mut self) -> Option<&'a str> {
        let s = self.rest.trim_ascii_start();
        let end = s.find(|c: char| c.is_ascii_whitespace()).unwrap_or(s.len());
        let (token, rest) = s.split_at(end);
        self.rest = rest;
        (!token.is_empty()).then_some(token)
    }

    /// The next token, from a later line if the current one is used up.
    fn token(&mut self) -> Option<&'a str> {
        loop {
            if let Some(token) = self.token_on_line() {
                return Some(token);
            }
            self.rest = self.lines.next()?;
            self.line += 1;
        }
    }

    /// The unread rest of the current line, trimmed.
    fn rest_of_line(&mut self) -> &'a str {
        std::mem::take(&mut self.rest).trim_ascii()
    }
}

/// A block being read: a joint's `{ ... }`, or the `End Site { ... }` inside it.
struct Open {
    joint: usize,
    end_site: bool,
    has_offset: bool,
    has_channels: bool,
}

struct Parser<'a> {
    tokens: Tokens<'a>,
    file: &'a Path,
}

impl<'a> Parser<'a> {
    fn error(&self, line: usize, message: impl Into<String>) -> BvhError {
        BvhError {
            file: self.file.to_path_buf(),
            line,
            message: message.into(),
        }
    }

    /// An error on the line of the last token.
    fn here(&self, message: impl Into<String>) -> BvhError {
        // max(1): an empty file has no line 1, but line 0 means "not about a line".
        self.error(self.tokens.line.max(1), message)
    }

    /// The next token, which must be `expected` (case-insensitive) and on the current line
    /// when `same_line`.
    fn expect(&mut self, expected: &str, same_line: bool) -> Result<(), BvhError> {
        let token = if same_line {
            self.tokens.token_on_line()
        } else {
            self.tokens.token()
        };
        match token {
            Some(t) if t.eq_ignore_ascii_case(expected) => Ok(()),
            Some(t) => Err(self.here(format!("expected '{expected}', found '{t}'"))),
            None if same_line => Err(self.here(format!("expected '{expected}' on this line"))),
            None => Err(self.here(format!("unexpected end of file, expected '{expected}'"))),
        }
    }

    /// Requires the rest of the current line to be empty.
    fn end_of_line(&mut self) -> Result<(), BvhError> {
        match self.tokens.token_on_line() {
            Some(t) => Err(self.here(format!("unexpected '{t}' at the end of the line"))),
            None => Ok(()),
        }
    }

    fn parse(mut self, text_len: usize) -> Result<Bvh, BvhError> {
        match self.tokens.token() {
            Some(t) if t.eq_ignore_ascii_case("HIERARCHY") => self.end_of_line()?,
            Some(t) => return Err(self.here(format!("expected 'HIERARCHY', found '{t}'"))),
            None => return Err(self.here("empty file")),
        }
        let joints = self.hierarchy()?;
        let motion_line = self.tokens.line;
        self.end_of_line()?;

        self.expect("Frames:", false)?;
        let frames_token = self.tokens.token_on_line().unwrap_or("");
        let frames: usize = frames_token.parse().map_err(|_| {
            self.here(format!(
                "Frames: needs a whole number, found '{frames_token}'"
            ))
        })?;
        self.end_of_line()?;
        self.expect("Frame", false)?;
        self.expect("Time:", true)?;
        let time_token = self.tokens.token_on_line().unwrap_or("");
        let frame_time = match time_token.parse::<f32>() {
            Ok(t) if t.is_finite() && t > 0.0 => t,
            _ => {
                return Err(self.here(format!(
                    "frame time must be a positive number, found '{time_token}'"
                )))
            }
        };
        self.end_of_line()?;

        let width: usize = joints.iter().map(|j| j.channels.len()).sum();
        if width == 0 && frames > 0 {
            return Err(self.error(
                motion_line,
                format!("Frames: {frames} but the hierarchy has no channels"),
            ));
        }
        // Every value takes at least two bytes, which bounds the reservation on lying headers.
        let capacity = frames.saturating_mul(width).min(text_len / 2 + width);
        let mut motion = Vec::with_capacity(capacity);
        let mut read = 0;
        // Moved out so the loop body may borrow `self` for errors.
        let lines = std::mem::replace(&mut self.tokens.lines, "".lines());
        for text in lines {
            self.tokens.line += 1;
            let line = self.tokens.line;
            let start = motion.len();
            for token in text.split_ascii_whitespace() {
                if motion.len() - start == width {
                    let found = text.split_ascii_whitespace().count();
                    return Err(self.error(line, format!("expected {width} values, found {found}")));
                }
                motion.push(parse_number(token).map_err(|m| self.error(line, m))?);
            }
            let found = motion.len() - start;
            if found == 0 {
                continue; // blank line
            }
            if found < width {
                return Err(self.error(line, format!("expected {width} values, found {found}")));
            }
            if read == frames {
                return Err(self.error(line, format!("more motion lines than Frames: {frames}")));
            }
            read += 1;
        }
        if read < frames {
            return Err(self.here(format!(
                "file ends after {read} of {frames} frames (Frames: {frames})"
            )));
        }
        Ok(Bvh {
            joints,
            frame_time,
            motion,
        })
    }

    /// Reads the joint blocks up to and including the `MOTION` keyword.
    fn hierarchy(&mut self) -> Result<Vec<BvhJoint>, BvhError> {
        let mut joints: Vec<BvhJoint> = Vec::new();
        let mut names: HashSet<&str> = HashSet::new();
        // Open blocks, innermost last. An explicit stack: deep nesting must not overflow.
        let mut open: Vec<Open> = Vec::new();
        loop {
            let Some(token) = self.tokens.token() else {
                return Err(match open.last() {
                    Some(o) => self.here(format!(
                        "unexpected end of file inside joint '{}'",
                        joints[o.joint].name
                    )),
                    None if joints.is_empty() => self.here("empty hierarchy: no ROOT"),
                    None => self.here("missing MOTION section"),
                });
            };
            let keyword = |k: &str| token.eq_ignore_ascii_case(k);
            if keyword("ROOT") || keyword("JOINT") {
                match open.last() {
                    Some(_) if keyword("ROOT") => {
                        return Err(self.here("ROOT inside a joint block"));
                    }
                    None if keyword("JOINT") => {
                        return Err(self.here("JOINT outside a joint block"));
                    }
                    Some(o) if o.end_site => return Err(self.here("JOINT inside an End Site")),
                    _ => {}
                }
                // The name is the rest of the line, so it may contain spaces; a brace may
                // follow it on the same line.
                let rest = self.tokens.rest_of_line();
                let (name, brace) = match rest.strip_suffix('{') {
                    Some(name) => (name.trim_ascii_end(), true),
                    None => (rest, false),
                };
                if name.is_empty() {
                    return Err(self.here(format!("{token} without a name")));
                }
                if name.contains(['{', '}']) {
                    return Err(self.here(format!("joint name '{name}' contains a brace")));
                }
                if !names.insert(name) {
                    return Err(self.here(format!("duplicate joint name '{name}'")));
                }
                if !brace {
                    self.expect("{", false)?;
                }
                open.push(Open {
                    joint: joints.len(),
                    end_site: false,
                    has_offset: false,
                    has_channels: false,
                });
                joints.push(BvhJoint {
                    name: name.to_string(),
                    parent: open.len().checked_sub(2).map(|i| open[i].joint),
                    offset: Vec3::ZERO,
                    channels: Vec::new(),
                    end_site: None,
                });
            } else if keyword("End") {
                let joint = match open.last() {
                    Some(o) if !o.end_site => o.joint,
                    Some(_) => return Err(self.here("End Site inside an End Site")),
                    None => return Err(self.here("End Site outside a joint block")),
                };
                self.expect("Site", true)?;
                if joints[joint].end_site.is_some() {
                    return Err(self.here(format!(
                        "joint '{}' has a second End Site",
                        joints[joint].name
                    )));
                }
                match self.tokens.token_on_line() {
                    Some("{") => self.end_of_line()?,
                    Some(t) => return Err(self.here(format!("expected '{{', found '{t}'"))),
                    None => self.expect("{", false)?,
                }
                // Marks the End Site as present; its OFFSET fills it in.
                joints[joint].end_site = Some(Vec3::ZERO);
                open.push(Open {
                    joint,
                    end_site: true,
                    has_offset: false,
                    has_channels: false,
                });
            } else if keyword("OFFSET") {
                let line = self.tokens.line;
                let Some(o) = open.last_mut() else {
                    return Err(self.here("OFFSET outside a joint block"));
                };
                if std::mem::replace(&mut o.has_offset, true) {
                    return Err(self.here("second OFFSET in a block"));
                }
                let (joint, end_site) = (o.joint, o.end_site);
                let offset = self.vec3().map_err(|m| self.error(line, m))?;
                if end_site {
                    joints[joint].end_site = Some(offset);
                } else {
                    joints[joint].offset = offset;
                }
            } else if keyword("CHANNELS") {
                let o = match open.last_mut() {
                    Some(o) if !o.end_site => o,
                    Some(_) => return Err(self.here("CHANNELS inside an End Site")),
                    None => return Err(self.here("CHANNELS outside a joint block")),
                };
                if std::mem::replace(&mut o.has_channels, true) {
                    return Err(self.here("second CHANNELS in a joint"));
                }
                let joint = o.joint;
                joints[joint].channels = self.channels()?;
            } else if token == "}" {
                let Some(o) = open.pop() else {
                    return Err(self.here("unbalanced '}': no block is open"));
                };
                let name = &joints[o.joint].name;
                if !o.has_offset {
                    let block = if o.end_site { "End Site of" } else { "joint" };
                    return Err(self.here(format!("{block} '{name}' has no OFFSET")));
                }
                if !o.end_site && !o.has_channels {
                    return Err(self.here(format!("joint '{name}' has no CHANNELS")));
                }
            } else if keyword("MOTION") {
                if let Some(o) = open.last() {
                    return Err(self.here(format!(
                        "MOTION inside joint '{}': unbalanced braces, missing '}}'",
                        joints[o.joint].name
                    )));
                }
                if joints.is_empty() {
                    return Err(self.here("empty hierarchy: no ROOT before MOTION"));
                }
                return Ok(joints);
            } else {
                return Err(self.here(format!("unexpected '{token}'")));
            }
        }
    }

    /// Exactly three numbers, on the current line.
    fn vec3(&mut self) -> Result<Vec3, String> {
        let mut v = [0.0; 3];
        let mut found = 0;
        while let Some(token) = self.tokens.token_on_line() {
            if found == 3 {
                return Err("OFFSET needs 3 numbers, found more".into());
            }
            v[found] = parse_number(token)?;
            found += 1;
        }
        if found < 3 {
            return Err(format!("OFFSET needs 3 numbers, found {found}"));
        }
        Ok(Vec3::from_array(v))
    }

    /// The count and names after `CHANNELS`, all on the current line.
    fn channels(&mut self) -> Result<Vec<Channel>, BvhError> {
        let count_token = self.tokens.token_on_line().unwrap_or("");
        let count: usize = match count_token.parse() {
            Ok(n) if n <= 6 => n,
            _ => {
                return Err(self.here(format!(
                    "CHANNELS needs a count from 0 to 6, found '{count_token}'"
                )))
            }
        };
        let mut channels = Vec::with_capacity(count);
        while let Some(name) = self.tokens.token_on_line() {
            let channel = Channel::from_name(name)
                .ok_or_else(|| self.here(format!("unknown channel name '{name}'")))?;
            if channels.contains(&channel) {
                return Err(self.here(format!("channel {name} listed twice")));
            }
            channels.push(channel);
        }
        if channels.len() != count {
            return Err(self.here(format!(
                "CHANNELS says {count} but lists {} names",
                channels.len()
            )));
        }
        Ok(channels)
    }
}

/// A finite number; `nan`, `inf` and out-of-range values like `1e999` are errors.
fn parse_number(token: &str) -> Result<f32, String> {
    match token.parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("value '{token}' is not finite")),
        Err(_) => Err(format!("'{token}' is not a number")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_track_lines_across_crlf_and_blank_lines() {
        let mut t = Tokens::new("a b\r\n\r\n\t c  \r\nd");
        let mut seen = Vec::new();
        while let Some(token) = t.token() {
            seen.push((t.line, token));
        }
        assert_eq!(seen, [(1, "a"), (1, "b"), (3, "c"), (4, "d")]);
    }
}
