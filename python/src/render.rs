//! The `rgb_array` frame: a top view of the ground around the character.

use glam::{Vec2, Vec3};
use mmrl::output::png::{Image, Rgb};
use mmrl::tasks::task_env::TaskEnv;

/// Pixels a side.
const SIZE: u32 = 480;
/// Metres the view spans, centred on the character.
const SPAN_M: f32 = 12.0;

const GROUND: Rgb = [244, 242, 236];
const GRID: Rgb = [222, 219, 210];
const BOX: Rgb = [120, 128, 140];
const PATH: Rgb = [60, 120, 210];
const GOAL: Rgb = [40, 160, 80];
const BODY: Rgb = [200, 80, 40];

/// The character (its skeleton seen from above), its goal and the line to it, its path and
/// the boxes near it.
pub fn top_view(env: &TaskEnv) -> Image {
    let goal_env = env.goal_env();
    let root = goal_env.matcher.root_position;
    let centre = Vec2::new(root.x, root.z);
    let scale = SIZE as f32 / SPAN_M;
    // Seen from above, as `mmrl play`'s path plot: +z up the image, so +x to the left.
    let px = |p: Vec2| {
        let d = (p - centre) * scale;
        Vec2::new(SIZE as f32 / 2.0 - d.x, SIZE as f32 / 2.0 - d.y)
    };
    let mut image = Image::new(SIZE, SIZE, GROUND);
    draw_grid(&mut image, centre, &px);
    if let Some(obstacles) = env.obstacles() {
        for b in &obstacles.boxes {
            let (u, v) = (b.axis * b.half_extents.x, b.axis.perp() * b.half_extents.y);
            let corners = [
                b.center + u + v,
                b.center - u + v,
                b.center - u - v,
                b.center + u - v,
            ];
            image.convex(&corners.map(px), BOX, 0.9);
        }
    }
    if let Some(path) = env.path_task() {
        let points: Vec<Vec2> = path.path.way.points().iter().map(|&p| px(p)).collect();
        image.polyline(&points, 2.0, PATH);
    }
    let goal = ground(goal_env.goal);
    let radius = goal_env.config.success_radius_m * scale;
    image.ring(px(goal), radius.max(3.0), 2.0, GOAL);
    // The way to the goal, which is often beyond the view.
    image.line(px(centre), px(goal), 1.0, GOAL);
    if let Some(output) = goal_env.output.as_ref() {
        let joints = &output.pose.world_positions;
        for (j, parent) in goal_env.matcher.db.skeleton.parents.iter().enumerate() {
            if let Some(p) = parent {
                image.line(px(ground(joints[*p])), px(ground(joints[j])), 2.5, BODY);
            }
        }
    }
    let facing = goal_env.matcher.root_rotation * Vec3::Z;
    let ahead = centre + Vec2::new(facing.x, facing.z).normalize_or_zero() * 0.5;
    image.disc(px(centre), 5.0, BODY, 1.0);
    image.line(px(centre), px(ahead), 2.0, BODY);
    image
}

/// Lines every metre, fixed to the ground, so the view shows the character moving.
fn draw_grid(image: &mut Image, centre: Vec2, px: &impl Fn(Vec2) -> Vec2) {
    let half = SPAN_M / 2.0 + 1.0;
    let (x0, x1) = (
        (centre.x - half).floor() as i32,
        (centre.x + half).ceil() as i32,
    );
    let (z0, z1) = (
        (centre.y - half).floor() as i32,
        (centre.y + half).ceil() as i32,
    );
    for x in x0..=x1 {
        let (a, b) = (
            Vec2::new(x as f32, z0 as f32),
            Vec2::new(x as f32, z1 as f32),
        );
        image.line(px(a), px(b), 1.0, GRID);
    }
    for z in z0..=z1 {
        let (a, b) = (
            Vec2::new(x0 as f32, z as f32),
            Vec2::new(x1 as f32, z as f32),
        );
        image.line(px(a), px(b), 1.0, GRID);
    }
}

fn ground(p: Vec3) -> Vec2 {
    Vec2::new(p.x, p.z)
}
