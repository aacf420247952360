//! The scene of the viewer's tests (`serve.rs` and the browser test).

/// 120 particles of water in air, so the air's heat shows.
pub const SCENE: &str = r#"
[simulation]
particle_radius = 0.01
frames = 30
[container]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
[thermal]
time_scale = 1000.0
[air]
temperature = 20.0
heat_transfer = 50.0
[[liquid]]
box = { min = [0.0, 0.0, 0.0], max = [0.12, 0.04, 0.2] }
temperature = 20.0
"#;
