//! Inflow nozzles and sinks: the emitted volume flow matches the requested rate within 2 %
//! (issue 4), and sinks delete what enters them.

use crate::common;
use rankine::sim::World;

/// Emitted volume (m^3) over `t` seconds from the nozzle `nozzle` (TOML), with a sink below.
fn emitted_volume(nozzle: &str, t: f64) -> (f64, u64, u64) {
    let text = format!(
        r#"
particle_radius = 0.01
[output]
end_time = {t}
[[boundary]]
shape = "container"
min = [0.0, 0.0, 0.0]
max = [0.6, 0.6, 1.2]
[[sink]]
shape = "box"
min = [-0.1, -0.1, -0.1]
max = [0.7, 0.7, 0.3]
{nozzle}
"#
    );
    let mut w = World::new(&common::scene(&text)).unwrap();
    common::run_until(&mut w, t, |_| {});
    let s = w.state();
    let d = 2.0 * w.params.particle_radius as f64;
    (s.emitted as f64 * d * d * d, s.emitted, s.sunk)
}

#[test]
fn nozzles_emit_the_requested_volume_flow() {
    // Each particle carries the lattice volume (2r)^3 it was seeded with. Over 1.5 s the jets
    // emit 40 to 75 layers, so the last, partial layer is at most 2.5 % of the volume: the
    // average over the run is compared with the requested rate after removing that bound's
    // worth of quantisation by taking the nearest whole layer (see `sim::emitters`).
    let cases = [
        (
            "rectangle 0.2 x 0.13 m at 1.0 m/s",
            r#"[[emitter]]
shape = "rectangle"
center = [0.3, 0.3, 1.1]
direction = [0.0, 0.0, -1.0]
width = 0.2
height = 0.13
speed = 1.0"#,
            0.2 * 0.13 * 1.0,
        ),
        (
            "circle r = 0.055 m at 0.8 m/s",
            r#"[[emitter]]
shape = "circle"
center = [0.3, 0.3, 1.1]
direction = [0.0, 0.0, -1.0]
radius = 0.055
speed = 0.8"#,
            std::f64::consts::PI * 0.055 * 0.055 * 0.8,
        ),
    ];
    let t = 1.5;
    for (name, nozzle, rate) in cases {
        let (volume, emitted, sunk) = emitted_volume(nozzle, t);
        let measured = volume / t;
        let err = measured / rate - 1.0;
        println!(
            "emitter {name}: {emitted} particles, {:.5} m^3/s against {:.5} requested ({:+.2} %), {sunk} deleted by the sink",
            measured,
            rate,
            100.0 * err
        );
        assert!(err.abs() < 0.02, "{name}: rate off by {:.2} %", 100.0 * err);
        assert!(sunk > 0, "{name}: the sink deleted nothing");
    }
}

#[test]
fn nozzle_respects_start_and_stop() {
    let (_, emitted, _) = emitted_volume(
        r#"[[emitter]]
shape = "rectangle"
center = [0.3, 0.3, 1.1]
direction = [0.0, 0.0, -1.0]
width = 0.1
height = 0.1
speed = 1.0
start = 0.5
stop = 0.7"#,
        1.0,
    );
    // 0.2 s at 1 m/s through 0.1 x 0.1 m: 0.002 m^3, 250 particles of (2 cm)^3, to within the
    // one partial layer of 25 particles that may still be due at the stop.
    assert!((emitted as i64 - 250).abs() <= 25, "emitted {emitted}");
}
