//! PNG plots drawn by a small anti-aliased rasterizer with a built-in 5x7 bitmap font (no
//! system fonts): the top-down view of a recording, and the learning curve of a training run.

use crate::output::{write_atomic, OutputError};
use crate::tasks::recording::Recording;
use glam::Vec2;
use std::path::Path;

pub type Rgb = [u8; 3];

const WHITE: Rgb = [255, 255, 255];
const BLACK: Rgb = [0, 0, 0];
const GRID: Rgb = [226, 230, 236];
const GRID_MAJOR: Rgb = [200, 206, 215];
const TEXT: Rgb = [40, 44, 52];
const BOX: Rgb = [120, 110, 100];
const REACHED: Rgb = [40, 160, 80];
/// A path to follow (path task).
const WAY: Rgb = [150, 200, 235];
const MISSED: Rgb = [210, 50, 70];
const RETURN: Rgb = [40, 100, 200];

/// An RGB image to draw on. Pixel `(x, y)` covers `[x, x + 1) x [y, y + 1)`; y runs down.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    /// Row-major, 3 bytes a pixel.
    pub rgb: Vec<u8>,
}

impl Image {
    pub fn new(width: u32, height: u32, background: Rgb) -> Self {
        Self {
            width,
            height,
            rgb: background
                .iter()
                .copied()
                .cycle()
                .take(width as usize * height as usize * 3)
                .collect(),
        }
    }

    /// Mixes `color` into a pixel with weight `alpha` (0..=1); outside the image, nothing.
    fn blend(&mut self, x: i64, y: i64, color: Rgb, alpha: f32) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 || alpha <= 0.0 {
            return;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        let a = alpha.min(1.0);
        for k in 0..3 {
            let old = self.rgb[i + k] as f32;
            self.rgb[i + k] = (old + (color[k] as f32 - old) * a).round() as u8;
        }
    }

    /// Calls `coverage(pixel centre)` for every pixel of the box `lo..hi` inside the image
    /// and blends by what it returns.
    fn shade(
        &mut self,
        lo: Vec2,
        hi: Vec2,
        color: Rgb,
        alpha: f32,
        coverage: impl Fn(Vec2) -> f32,
    ) {
        let x0 = lo.x.floor().max(0.0) as i64;
        let y0 = lo.y.floor().max(0.0) as i64;
        let x1 = hi.x.ceil().min(self.width as f32) as i64;
        let y1 = hi.y.ceil().min(self.height as f32) as i64;
        for y in y0..y1 {
            for x in x0..x1 {
                let c = coverage(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                self.blend(x, y, color, alpha * c.clamp(0.0, 1.0));
            }
        }
    }

    /// A segment `width` pixels wide with round ends.
    pub fn line(&mut self, a: Vec2, b: Vec2, width: f32, color: Rgb) {
        let r = width / 2.0;
        let pad = Vec2::splat(r + 1.0);
        let ab = b - a;
        let len2 = ab.length_squared().max(1e-12);
        self.shade(a.min(b) - pad, a.max(b) + pad, color, 1.0, |p| {
            let s = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
            r + 0.5 - p.distance(a + ab * s)
        });
    }

    pub fn polyline(&mut self, points: &[Vec2], width: f32, color: Rgb) {
        for w in points.windows(2) {
            self.line(w[0], w[1], width, color);
        }
    }

    pub fn disc(&mut self, center: Vec2, radius: f32, color: Rgb, alpha: f32) {
        let pad = Vec2::splat(radius + 1.0);
        self.shade(center - pad, center + pad, color, alpha, |p| {
            radius + 0.5 - p.distance(center)
        });
    }

    pub fn ring(&mut self, center: Vec2, radius: f32, width: f32, color: Rgb) {
        let pad = Vec2::splat(radius + width + 1.0);
        self.shade(center - pad, center + pad, color, 1.0, |p| {
            width / 2.0 + 0.5 - (p.distance(center) - radius).abs()
        });
    }

    /// Fills a convex polygon (either winding).
    pub fn convex(&mut self, points: &[Vec2], color: Rgb, alpha: f32) {
        if points.len() < 3 {
            return;
        }
        let area: f32 = (0..points.len())
            .map(|i| points[i].perp_dot(points[(i + 1) % points.len()]))
            .sum();
        let (lo, hi) = points.iter().fold(
            (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let sign = area.signum();
        self.shade(lo - Vec2::ONE, hi + Vec2::ONE, color, alpha, |p| {
            // Signed distance outside the nearest edge line; inside, all are negative.
            let outside = (0..points.len())
                .map(|i| {
                    let a = points[i];
                    let e = points[(i + 1) % points.len()] - a;
                    -sign * e.perp_dot(p - a) / e.length().max(1e-6)
                })
                .fold(f32::NEG_INFINITY, f32::max);
            0.5 - outside
        });
    }

    /// Solid axis-aligned rectangle of whole pixels.
    fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, color: Rgb) {
        for y in y0..y1 {
            for x in x0..x1 {
                self.blend(x, y, color, 1.0);
            }
        }
    }

    /// Text in the 5x7 font, `scale` pixels a font pixel, top-left at `(x, y)`.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, color: Rgb) {
        for (k, ch) in text.chars().enumerate() {
            let columns = glyph(ch);
            let left = x + k as i64 * 6 * scale;
            for (c, bits) in columns.iter().enumerate() {
                for row in 0..7 {
                    if bits >> row & 1 == 1 {
                        let px = left + c as i64 * scale;
                        let py = y + row * scale;
                        self.fill_rect(px, py, px + scale, py + scale, color);
                    }
                }
            }
        }
    }

    /// Width in pixels of `text` at `scale`.
    pub fn text_width(text: &str, scale: i64) -> i64 {
        (text.chars().count() as i64 * 6 - 1).max(0) * scale
    }

    /// The image as PNG bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut encoder = ::png::Encoder::new(&mut bytes, self.width, self.height);
        encoder.set_color(::png::ColorType::Rgb);
        encoder.set_depth(::png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .expect("a PNG header writes to memory");
        writer
            .write_image_data(&self.rgb)
            .expect("an RGB image of its own size encodes");
        writer.finish().expect("a PNG finishes in memory");
        bytes
    }
}

/// The columns of a 5x7 glyph (bit 0 is the top row); the classic LCD font, printable ASCII.
fn glyph(ch: char) -> [u8; 5] {
    #[rustfmt::skip]
    const FONT: [[u8; 5]; 95] = [
        [0x00,0x00,0x00,0x00,0x00], [0x00,0x00,0x5F,0x00,0x00], [0x00,0x07,0x00,0x07,0x00], // ' ' ! "
        [0x14,0x7F,0x14,0x7F,0x14], [0x24,0x2A,0x7F,0x2A,0x12], [0x23,0x13,0x08,0x64,0x62], // # $ %
        [0x36,0x49,0x56,0x20,0x50], [0x00,0x08,0x07,0x03,0x00], [0x00,0x1C,0x22,0x41,0x00], // & ' (
        [0x00,0x41,0x22,0x1C,0x00], [0x2A,0x1C,0x7F,0x1C,0x2A], [0x08,0x08,0x3E,0x08,0x08], // ) * +
        [0x00,0x50,0x30,0x00,0x00], [0x08,0x08,0x08,0x08,0x08], [0x00,0x60,0x60,0x00,0x00], // , - .
        [0x20,0x10,0x08,0x04,0x02], [0x3E,0x51,0x49,0x45,0x3E], [0x00,0x42,0x7F,0x40,0x00], // / 0 1
        [0x42,0x61,0x51,0x49,0x46], [0x21,0x41,0x45,0x4B,0x31], [0x18,0x14,0x12,0x7F,0x10], // 2 3 4
        [0x27,0x45,0x45,0x45,0x39], [0x3C,0x4A,0x49,0x49,0x30], [0x01,0x71,0x09,0x05,0x03], // 5 6 7
        [0x36,0x49,0x49,0x49,0x36], [0x06,0x49,0x49,0x29,0x1E], [0x00,0x36,0x36,0x00,0x00], // 8 9 :
        [0x00,0x56,0x36,0x00,0x00], [0x08,0x14,0x22,0x41,0x00], [0x14,0x14,0x14,0x14,0x14], // ; < =
        [0x00,0x41,0x22,0x14,0x08], [0x02,0x01,0x51,0x09,0x06], [0x3E,0x41,0x5D,0x59,0x4E], // > ? @
        [0x7E,0x11,0x11,0x11,0x7E], [0x7F,0x49,0x49,0x49,0x36], [0x3E,0x41,0x41,0x41,0x22], // A B C
        [0x7F,0x41,0x41,0x22,0x1C], [0x7F,0x49,0x49,0x49,0x41], [0x7F,0x09,0x09,0x09,0x01], // D E F
        [0x3E,0x41,0x49,0x49,0x7A], [0x7F,0x08,0x08,0x08,0x7F], [0x00,0x41,0x7F,0x41,0x00], // G H I
        [0x20,0x40,0x41,0x3F,0x01], [0x7F,0x08,0x14,0x22,0x41], [0x7F,0x40,0x40,0x40,0x40], // J K L
        [0x7F,0x02,0x0C,0x02,0x7F], [0x7F,0x04,0x08,0x10,0x7F], [0x3E,0x41,0x41,0x41,0x3E], // M N O
        [0x7F,0x09,0x09,0x09,0x06], [0x3E,0x41,0x51,0x21,0x5E], [0x7F,0x09,0x19,0x29,0x46], // P Q R
        [0x46,0x49,0x49,0x49,0x31], [0x01,0x01,0x7F,0x01,0x01], [0x3F,0x40,0x40,0x40,0x3F], // S T U
        [0x1F,0x20,0x40,0x20,0x1F], [0x3F,0x40,0x38,0x40,0x3F], [0x63,0x14,0x08,0x14,0x63], // V W X
        [0x07,0x08,0x70,0x08,0x07], [0x61,0x51,0x49,0x45,0x43], [0x00,0x7F,0x41,0x41,0x00], // Y Z [
        [0x02,0x04,0x08,0x10,0x20], [0x00,0x41,0x41,0x7F,0x00], [0x04,0x02,0x01,0x02,0x04], // \ ] ^
        [0x40,0x40,0x40,0x40,0x40], [0x00,0x01,0x02,0x04,0x00], [0x20,0x54,0x54,0x54,0x78], // _ ` a
        [0x7F,0x48,0x44,0x44,0x38], [0x38,0x44,0x44,0x44,0x20], [0x38,0x44,0x44,0x48,0x7F], // b c d
        [0x38,0x54,0x54,0x54,0x18], [0x08,0x7E,0x09,0x01,0x02], [0x08,0x54,0x54,0x54,0x38], // e f g
        [0x7F,0x08,0x04,0x04,0x78], [0x00,0x44,0x7D,0x40,0x00], [0x20,0x40,0x44,0x3D,0x00], // h i j
        [0x7F,0x10,0x28,0x44,0x00], [0x00,0x41,0x7F,0x40,0x00], [0x7C,0x04,0x18,0x04,0x78], // k l m
        [0x7C,0x08,0x04,0x04,0x78], [0x38,0x44,0x44,0x44,0x38], [0x7C,0x14,0x14,0x14,0x08], // n o p
        [0x08,0x14,0x14,0x18,0x7C], [0x7C,0x08,0x04,0x04,0x08], [0x48,0x54,0x54,0x54,0x20], // q r s
        [0x04,0x3F,0x44,0x40,0x20], [0x3C,0x40,0x40,0x20,0x7C], [0x1C,0x20,0x40,0x20,0x1C], // t u v
        [0x3C,0x40,0x30,0x40,0x3C], [0x44,0x28,0x10,0x28,0x44], [0x0C,0x50,0x50,0x50,0x3C], // w x y
        [0x44,0x64,0x54,0x4C,0x44], [0x00,0x08,0x36,0x41,0x00], [0x00,0x00,0x7F,0x00,0x00], // z { |
        [0x00,0x41,0x36,0x08,0x00], [0x02,0x01,0x02,0x04,0x02],                             // } ~
    ];
    let i = ch as usize;
    if (0x20..0x7F).contains(&i) {
        FONT[i - 0x20]
    } else {
        FONT['?' as usize - 0x20]
    }
}

/// A step of 1, 2 or 5 times a power of ten giving about `count` intervals over `span`.
fn nice_step(span: f64, count: f64) -> f64 {
    let raw = (span / count).max(1e-12);
    let power = 10f64.powf(raw.log10().floor());
    let m = raw / power;
    power
        * if m < 1.5 {
            1.0
        } else if m < 3.5 {
            2.0
        } else if m < 7.5 {
            5.0
        } else {
            10.0
        }
}

/// A tick label: thousands as `k`, millions as `M`, decimals as the step needs.
fn tick_label(v: f64, step: f64) -> String {
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    let (value, step, suffix) = if v.abs() >= 1e6 || step >= 1e6 {
        (v / 1e6, step / 1e6, "M")
    } else if v.abs() >= 1e3 || step >= 1e3 {
        (v / 1e3, step / 1e3, "k")
    } else {
        (v, step, "")
    };
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    let text = trim(format!("{value:.decimals$}"));
    if text == "0" || text == "-0" {
        return "0".into();
    }
    format!("{text}{suffix}")
}

// ---- the top-down view of a recording ----

/// Maps ground points `(x, z)` to pixels, seen from above with +z up the image (so +x runs
/// left, as it does for someone above the character facing +z: the view is not mirrored).
struct TopDown {
    center: Vec2,
    scale: f32,
    origin: Vec2,
}

impl TopDown {
    fn px(&self, p: Vec2) -> Vec2 {
        self.origin + Vec2::new(-(p.x - self.center.x), -(p.y - self.center.y)) * self.scale
    }
}

/// A top-down plot of the recording: the root's path (blue at the start to red at the end),
/// the goals (green when reached, red when not), the boxes where they start (faint) and end,
/// a 1-metre grid, a scale bar and the axes.
pub fn plot_path(rec: &Recording) -> Image {
    const SIZE: u32 = 900;
    const MARGIN: f32 = 50.0;
    let mut img = Image::new(SIZE, SIZE, WHITE);
    let path: Vec<Vec2> = rec
        .frames
        .iter()
        .map(|f| Vec2::new(f.root_position.x, f.root_position.z))
        .collect();
    let goals: Vec<Vec2> = rec
        .goals
        .iter()
        .map(|g| Vec2::new(g.position.x, g.position.z))
        .collect();
    let ways = rec.paths.iter().flat_map(|w| &w.points);
    let (lo, hi) = path.iter().chain(&goals).chain(ways).fold(
        (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let span = (hi - lo).max_element().max(2.0) + 3.0;
    let view = TopDown {
        center: (lo + hi) / 2.0,
        scale: (SIZE as f32 - 2.0 * MARGIN) / span,
        origin: Vec2::splat(SIZE as f32 / 2.0),
    };
    // Grid: 1 m, or 5 m when metres would be too dense; every fifth line darker.
    let cell = if view.scale < 8.0 { 5.0 } else { 1.0 };
    let half = span / 2.0 + MARGIN / view.scale;
    let first = |c: f32| ((c - half) / cell).floor() as i64;
    let last = |c: f32| ((c + half) / cell).ceil() as i64;
    for k in first(view.center.x)..=last(view.center.x) {
        let x = k as f32 * cell;
        let color = if k % 5 == 0 { GRID_MAJOR } else { GRID };
        let a = view.px(Vec2::new(x, view.center.y - half));
        let b = view.px(Vec2::new(x, view.center.y + half));
        img.line(a, b, 1.0, color);
    }
    for k in first(view.center.y)..=last(view.center.y) {
        let z = k as f32 * cell;
        let color = if k % 5 == 0 { GRID_MAJOR } else { GRID };
        let a = view.px(Vec2::new(view.center.x - half, z));
        let b = view.px(Vec2::new(view.center.x + half, z));
        img.line(a, b, 1.0, color);
    }

    if let Some(o) = &rec.obstacles {
        let h = o.area_size / 2.0;
        let c = o.area_center;
        let corners = [
            Vec2::new(-h, -h),
            Vec2::new(h, -h),
            Vec2::new(h, h),
            Vec2::new(-h, h),
            Vec2::new(-h, -h),
        ]
        .map(|d| view.px(c + d));
        img.polyline(&corners, 2.0, [190, 160, 110]);
        // Where the boxes started, faint, and where they are at the end.
        let first = o.samples.first().into_iter().map(|s| (s, 0.2));
        let last = o.samples.last().into_iter().map(|s| (s, 0.75));
        for (sample, alpha) in first.chain(last) {
            for (i, &c) in sample.centers.iter().enumerate() {
                let along = o.axes[i] * o.half_extents[i].x;
                let across = o.axes[i].perp() * o.half_extents[i].y;
                let quad = [
                    c + along + across,
                    c - along + across,
                    c - along - across,
                    c + along - across,
                ]
                .map(|p| view.px(p));
                img.convex(&quad, BOX, alpha);
            }
        }
    }

    // The path task's paths, under the root's path.
    for way in &rec.paths {
        let points: Vec<Vec2> = way.points.iter().map(|&p| view.px(p)).collect();
        img.polyline(&points, 7.0, WAY);
    }

    for (i, g) in rec.goals.iter().enumerate() {
        let color = if g.reached { REACHED } else { MISSED };
        let c = view.px(goals[i]);
        let r = (rec.success_radius_m * view.scale).max(5.0);
        img.disc(c, r, color, 0.18);
        img.ring(c, r, 2.0, color);
        let label = (i + 1).to_string();
        img.text(
            (c.x + r + 3.0) as i64,
            (c.y - r - 10.0) as i64,
            &label,
            2,
            color,
        );
    }

    // The path, coloured by time.
    let n = path.len().max(2) as f32;
    for (i, w) in path.windows(2).enumerate() {
        let s = i as f32 / (n - 1.0);
        let color = [
            (40.0 + 200.0 * s) as u8,
            (90.0 - 40.0 * s) as u8,
            (220.0 - 170.0 * s) as u8,
        ];
        img.line(view.px(w[0]), view.px(w[1]), 3.0, color);
    }
    if let (Some(&start), Some(&last), Some(end)) = (path.first(), path.last(), rec.frames.last()) {
        let p = view.px(start);
        img.disc(p, 6.0, [40, 90, 220], 1.0);
        img.ring(p, 6.0, 1.5, BLACK);
        // The character at the end, facing its way.
        let e = view.px(last);
        let f = Vec2::new(end.root_yaw.sin(), end.root_yaw.cos());
        let ahead = view.px(last + f) - e;
        let ahead = ahead.normalize_or(Vec2::NEG_Y);
        let side = ahead.perp();
        img.convex(
            &[
                e + ahead * 12.0,
                e - ahead * 6.0 + side * 7.0,
                e - ahead * 6.0 - side * 7.0,
            ],
            [240, 50, 50],
            1.0,
        );
        if rec.end == crate::tasks::recording::End::Collision {
            let d = 10.0;
            img.line(e + Vec2::new(-d, -d), e + Vec2::new(d, d), 3.0, BLACK);
            img.line(e + Vec2::new(-d, d), e + Vec2::new(d, -d), 3.0, BLACK);
        }
    }

    // Title.
    let reached = rec.goals.iter().filter(|g| g.reached).count();
    let task = match rec.task {
        crate::tasks::TaskKind::Obstacles => "obstacle task",
        crate::tasks::TaskKind::Goal => "goal task",
        crate::tasks::TaskKind::Path => "path task",
        crate::tasks::TaskKind::PointMass => "point-mass task",
    };
    let ended = if rec.end == crate::tasks::recording::End::Collision {
        ", ended by a collision"
    } else {
        ""
    };
    let title = format!(
        "{task}: {:.1} s, {reached} of {} goals reached{ended}",
        rec.duration_s(),
        rec.goals.len()
    );
    img.fill_rect(0, 0, SIZE as i64, 34, WHITE);
    img.text(12, 10, &title, 2, TEXT);

    // Scale bar, bottom left.
    let target = (SIZE as f32 * 0.2) / view.scale;
    let metres = nice_step(target as f64, 1.0) as f32;
    let bar = metres * view.scale;
    let (x0, y0) = (20.0, SIZE as f32 - 24.0);
    img.fill_rect(
        10,
        SIZE as i64 - 46,
        (30.0 + bar) as i64 + 40,
        SIZE as i64,
        WHITE,
    );
    img.line(Vec2::new(x0, y0), Vec2::new(x0 + bar, y0), 3.0, TEXT);
    img.line(Vec2::new(x0, y0 - 6.0), Vec2::new(x0, y0 + 6.0), 2.0, TEXT);
    img.line(
        Vec2::new(x0 + bar, y0 - 6.0),
        Vec2::new(x0 + bar, y0 + 6.0),
        2.0,
        TEXT,
    );
    let label = format!("{} m", tick_label(metres as f64, metres as f64));
    img.text(x0 as i64, (y0 - 20.0) as i64, &label, 2, TEXT);

    // Axes, bottom right: +z up the image, +x to the left.
    img.fill_rect(
        SIZE as i64 - 90,
        SIZE as i64 - 95,
        SIZE as i64,
        SIZE as i64,
        WHITE,
    );
    let o = Vec2::new(SIZE as f32 - 30.0, SIZE as f32 - 30.0);
    img.line(o, o + Vec2::new(0.0, -40.0), 2.0, [80, 120, 200]);
    img.text(o.x as i64 - 8, o.y as i64 - 56, "+z", 2, [80, 120, 200]);
    img.line(o, o + Vec2::new(-40.0, 0.0), 2.0, [200, 80, 80]);
    img.text(o.x as i64 - 70, o.y as i64 - 6, "+x", 2, [200, 80, 80]);
    img
}

// ---- the learning curve ----

/// Columns of a metrics CSV.
struct Metrics {
    steps: Vec<f64>,
    mean_return: Vec<f64>,
    success_rate: Vec<f64>,
}

/// Reads `steps`, `mean_return` and `success_rate` (found by name in the header) from a
/// metrics CSV. Empty fields read as missing values (NaN).
fn read_metrics(path: &Path) -> Result<Metrics, OutputError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_path(path)
        .map_err(|e| OutputError::new(path, format!("cannot read: {e}")))?;
    let names: Vec<String> = reader
        .headers()
        .map_err(|e| OutputError::new(path, format!("cannot read the header: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    if names.iter().all(|n| n.is_empty()) {
        return Err(OutputError::new(path, "empty file: expected a header line"));
    }
    let column = |name: &str| {
        names.iter().position(|n| n == name).ok_or_else(|| {
            OutputError::new(
                path,
                format!("no column {name:?} in the header ({})", names.join(",")),
            )
        })
    };
    let columns = [
        column("steps")?,
        column("mean_return")?,
        column("success_rate")?,
    ];
    let mut m = Metrics {
        steps: Vec::new(),
        mean_return: Vec::new(),
        success_rate: Vec::new(),
    };
    for record in reader.records() {
        let record = record.map_err(|e| OutputError::new(path, e.to_string()))?;
        let line = record.position().map_or(0, |p| p.line());
        if record.iter().all(str::is_empty) {
            continue;
        }
        let mut values = [0f64; 3];
        for (v, &c) in values.iter_mut().zip(&columns) {
            let field = record.get(c).unwrap_or("");
            *v = if field.is_empty() {
                f64::NAN
            } else {
                field.parse().map_err(|_| {
                    OutputError::new(
                        path,
                        format!("line {line}: {field:?} is not a number ({})", names[c]),
                    )
                })?
            };
        }
        if !values[0].is_finite() {
            return Err(OutputError::new(
                path,
                format!("line {line}: steps must be a number"),
            ));
        }
        m.steps.push(values[0]);
        m.mean_return.push(values[1]);
        m.success_rate.push(values[2]);
    }
    if m.steps.is_empty() {
        return Err(OutputError::new(path, "no data rows below the header"));
    }
    Ok(m)
}

/// One panel of a plot: a frame with ticks, and series drawn in it.
struct Panel {
    left: f32,
    top: f32,
    width: f32,
    height: f32,
    x: (f64, f64),
    y: (f64, f64),
}

impl Panel {
    fn px(&self, x: f64, y: f64) -> Vec2 {
        Vec2::new(
            self.left + ((x - self.x.0) / (self.x.1 - self.x.0)) as f32 * self.width,
            self.top + self.height - ((y - self.y.0) / (self.y.1 - self.y.0)) as f32 * self.height,
        )
    }

    fn axes(&self, img: &mut Image, title: &str, x_label: &str) {
        let (l, t, w, h) = (self.left, self.top, self.width, self.height);
        let ystep = nice_step(self.y.1 - self.y.0, 4.0);
        let mut v = (self.y.0 / ystep).ceil() * ystep;
        while v <= self.y.1 + ystep * 1e-6 {
            let p = self.px(self.x.0, v);
            img.line(Vec2::new(l, p.y), Vec2::new(l + w, p.y), 1.0, GRID);
            let text = tick_label(v, ystep);
            img.text(
                (l - 8.0) as i64 - Image::text_width(&text, 2),
                p.y as i64 - 7,
                &text,
                2,
                TEXT,
            );
            v += ystep;
        }
        let xstep = nice_step(self.x.1 - self.x.0, 6.0);
        let mut v = (self.x.0 / xstep).ceil() * xstep;
        while v <= self.x.1 + xstep * 1e-6 {
            let p = self.px(v, self.y.0);
            img.line(Vec2::new(p.x, t), Vec2::new(p.x, t + h), 1.0, GRID);
            let text = tick_label(v, xstep);
            img.text(
                p.x as i64 - Image::text_width(&text, 2) / 2,
                (t + h + 8.0) as i64,
                &text,
                2,
                TEXT,
            );
            v += xstep;
        }
        let frame = [
            Vec2::new(l, t),
            Vec2::new(l + w, t),
            Vec2::new(l + w, t + h),
            Vec2::new(l, t + h),
            Vec2::new(l, t),
        ];
        img.polyline(&frame, 1.5, TEXT);
        img.text(l as i64, (t - 24.0) as i64, title, 2, TEXT);
        img.text(
            (l + w) as i64 - Image::text_width(x_label, 2),
            (t + h + 28.0) as i64,
            x_label,
            2,
            TEXT,
        );
    }

    /// The series as lines through its finite points (gaps at missing values), and dots
    /// where a point stands alone.
    fn series(&self, img: &mut Image, xs: &[f64], ys: &[f64], color: Rgb) {
        let mut run: Vec<Vec2> = Vec::new();
        let flush = |run: &mut Vec<Vec2>, img: &mut Image| {
            if run.len() == 1 {
                img.disc(run[0], 3.0, color, 1.0);
            }
            img.polyline(run, 2.5, color);
            run.clear();
        };
        for (&x, &y) in xs.iter().zip(ys) {
            if y.is_finite() {
                run.push(self.px(x, y));
            } else {
                flush(&mut run, img);
            }
        }
        flush(&mut run, img);
    }
}

/// The range of the finite values, widened when flat, or `fallback` when there are none.
fn value_range(values: &[f64], fallback: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return fallback;
    }
    let pad = ((hi - lo) * 0.05).max(lo.abs().max(1.0) * 1e-3);
    (lo - pad, hi + pad)
}

/// Plots mean return and success rate against environment steps from `metrics_csv` (a header
/// with at least `steps`, `mean_return` and `success_rate`, found by name) into `out_png`.
pub fn plot_learning_curve(metrics_csv: &Path, out_png: &Path) -> Result<(), OutputError> {
    let m = read_metrics(metrics_csv)?;
    const W: u32 = 900;
    const H: u32 = 720;
    let mut img = Image::new(W, H, WHITE);
    let x = {
        let (lo, hi) = value_range(&m.steps, (0.0, 1.0));
        let lo = lo.max(0.0).min(m.steps[0]);
        (lo, if hi > lo { hi } else { lo + 1.0 })
    };
    let top = Panel {
        left: 110.0,
        top: 50.0,
        width: W as f32 - 140.0,
        height: 250.0,
        x,
        y: value_range(&m.mean_return, (-1.0, 1.0)),
    };
    let bottom = Panel {
        top: 400.0,
        y: (0.0, 1.0),
        ..top
    };
    top.axes(&mut img, "mean return", "steps");
    top.series(&mut img, &m.steps, &m.mean_return, RETURN);
    bottom.axes(&mut img, "success rate", "steps");
    bottom.series(&mut img, &m.steps, &m.success_rate, REACHED);
    write_atomic(out_png, &img.encode())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_numbers() {
        assert_eq!(nice_step(10.0, 5.0), 2.0);
        assert_eq!(nice_step(1_000_000.0, 4.0), 200_000.0);
        assert_eq!(tick_label(200_000.0, 200_000.0), "200k");
        assert_eq!(tick_label(1_500_000.0, 500_000.0), "1.5M");
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(-0.0, 0.2), "0");
    }
}
