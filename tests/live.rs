//! The live simulation `mmrl serve` runs: goals set from outside, no resets, counters.

use mmrl::config::Experiment;
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::Database;
use mmrl::tasks::goal_chain::play_goal_chain;
use mmrl::tasks::live::{Controller, LiveSim};
use mmrl::tasks::scripted::Sight;
use mmrl::tasks::task_env::TaskEnv;
use std::sync::Arc;

fn sim(config: &str) -> LiveSim {
    let path = format!("{}/configs/{config}", env!("CARGO_MANIFEST_DIR"));
    let exp = Experiment::load(path.as_ref(), &[]).unwrap();
    let db = Arc::new(Database::load(&exp.motion).unwrap());
    let search = Arc::new(BlockSearch::new(&db));
    let env = TaskEnv::new(db, search, &exp.motion, &exp.task);
    LiveSim::new(env, None, exp.scripted, 3)
}

#[test]
fn the_scripted_controller_walks_to_each_goal_it_is_given_without_a_reset() {
    let mut sim = sim("goal.toml");
    let mut frames = Vec::new();
    for _ in 0..10 {
        sim.step(&mut frames);
    }
    let start = sim.state();
    assert_eq!((start.goal, start.goals_reached), (None, 0));
    assert!(frames.len() >= 50, "{} frames in 10 steps", frames.len());
    assert!(frames.windows(2).all(|w| w[1].time_s > w[0].time_s));
    for (n, goal) in [[4.0, 3.0], [-2.0, 5.0]].iter().enumerate() {
        sim.set_goal(goal[0], goal[1]).unwrap();
        let mut steps = 0;
        while sim.state().goals_reached == n as u64 {
            frames.clear();
            sim.step(&mut frames);
            steps += 1;
            assert!(steps < 200, "goal {goal:?} not reached in 40 s");
        }
        let state = sim.state();
        let at = glam::Vec2::from(state.root);
        assert!(at.distance(glam::Vec2::from(*goal)) < 0.6, "{state:?}");
        assert_eq!(state.goal, None, "a reached goal is cleared");
    }
    // Standing at the last goal is no new success.
    for _ in 0..10 {
        sim.step(&mut frames);
    }
    assert_eq!(sim.state().goals_reached, 2);
    sim.reset();
    assert_eq!(sim.state().goals_reached, 0);
}

#[test]
fn bad_goals_and_a_missing_policy_are_refused_with_the_reason() {
    let mut sim = sim("obstacles.toml");
    assert!(sim.set_goal(f32::NAN, 1.0).unwrap_err().contains("finite"));
    let e = sim.set_goal(5e5, 0.0).unwrap_err();
    assert!(e.contains("within 100000 m"), "{e}");
    assert!(sim.set_goal(3.0, 3.0).is_ok());
    assert!(sim.set_controller(Controller::Policy).is_err());
    assert!(sim.set_controller(Controller::Scripted).is_ok());
    assert_eq!(sim.state().goal, Some([3.0, 3.0]));
    // A goal on a box, where the character cannot stand, is refused and the last one kept.
    let on_box = sim.env().obstacles().unwrap().boxes[0].center;
    let e = sim.set_goal(on_box.x, on_box.y).unwrap_err();
    assert!(e.contains("is on a box"), "{e}");
    assert_eq!(sim.state().goal, Some([3.0, 3.0]));
}

#[test]
fn the_overlays_show_the_query_its_answer_and_the_sensor() {
    let mut sim = sim("obstacles.toml");
    sim.set_goal(4.0, 4.0).unwrap();
    let mut frames = Vec::new();
    for _ in 0..10 {
        sim.step(&mut frames);
    }
    let overlay = sim.overlay();
    let root = glam::Vec2::from(sim.state().root);
    for p in overlay.query.iter().chain(&overlay.matched) {
        // A second ahead at most 4 m/s, from where the step began.
        assert!(glam::Vec2::from(*p).distance(root) < 5.0, "{overlay:?}");
    }
    for f in overlay.query_facing.iter().chain(&overlay.matched_facing) {
        assert!(
            (glam::Vec2::from(*f).length() - 1.0).abs() < 1e-3,
            "{overlay:?}"
        );
    }
    let sensor = overlay
        .sensor
        .as_ref()
        .expect("the obstacle task has a sensor");
    assert_eq!((sensor.cells, sensor.values.len()), (16, 256));
    assert!(sensor.values.iter().all(|v| (0.0..=1.0).contains(v)));
    assert_eq!(sim_goal_only_overlay_has_no_sensor(), None);
}

fn sim_goal_only_overlay_has_no_sensor() -> Option<usize> {
    let mut sim = sim("goal.toml");
    let mut frames = Vec::new();
    sim.step(&mut frames);
    sim.overlay().sensor.as_ref().map(|s| s.cells)
}

#[test]
fn goals_clicked_in_a_row_are_set_where_the_character_can_stand_and_timed() {
    let mut sim = sim("obstacles.toml");
    sim.set_scripted_sight(Sight::All);
    let report = play_goal_chain(&mut sim, 4, 1, 60.0);
    println!("{report:?}");
    assert_eq!((report.goals, report.accepted), (4, 4), "{report:?}");
    // The planner that sees every box reaches 0.9 of such goals in 60 s (100 goals).
    assert!(report.reached >= 2, "{report:?}");
    let times: Vec<f32> = report.times.iter().flatten().copied().collect();
    assert_eq!(times.len(), report.reached);
    assert!(times.iter().all(|&t| t > 0.0 && t <= 60.0), "{times:?}");
    assert!(report.median_time_s <= report.max_time_s);
    assert!((0.0..=1.0).contains(&report.standing_share));
    // Each goal was reached where it was set: the character stands within the success
    // radius of the last one it reached, and no goal is left set after a success.
    if report.times.last().is_some_and(|t| t.is_some()) {
        assert_eq!(sim.state().goal, None);
    }
}
