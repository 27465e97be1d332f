//! Smooth deterministic random curves (random knots joined by Catmull-Rom splines), and the
//! slow idle motions made of them.

use rand::Rng;

/// A smooth random signal of roughly unit amplitude over a time span.
pub struct Noise {
    start: f32,
    spacing: f32,
    knots: Vec<f32>,
}

impl Noise {
    /// A curve over `[start, start + seconds]` with a new random knot every `spacing` seconds.
    pub fn new(rng: &mut impl Rng, start: f32, seconds: f32, spacing: f32) -> Self {
        let count = (seconds / spacing).ceil() as usize + 4;
        let knots = (0..count).map(|_| rng.random_range(-1.0..1.0)).collect();
        Self {
            start,
            spacing,
            knots,
        }
    }

    pub fn at(&self, t: f32) -> f32 {
        let x = ((t - self.start) / self.spacing).max(0.0) + 1.0;
        let i = (x.floor() as usize).min(self.knots.len() - 3);
        let f = (x - i as f32).min(1.0);
        let (p0, p1, p2, p3) = (
            self.knots[i - 1],
            self.knots[i],
            self.knots[i + 1],
            self.knots[i + 2],
        );
        // Catmull-Rom: passes through the knots with slopes from their neighbours.
        0.5 * (2.0 * p1
            + (p2 - p0) * f
            + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * f * f
            + (3.0 * p1 - p0 - 3.0 * p2 + p3) * f * f * f)
    }
}

/// Slow random motions of a standing character: weight shift, looking around, swaying.
pub struct Idle {
    pub shift: Noise,
    pub look: Noise,
    pub lean: Noise,
}

impl Idle {
    pub fn new(rng: &mut impl Rng, start: f32, seconds: f32) -> Self {
        Self {
            shift: Noise::new(rng, start, seconds, 2.5),
            look: Noise::new(rng, start, seconds, 3.0),
            lean: Noise::new(rng, start, seconds, 4.0),
        }
    }
}
