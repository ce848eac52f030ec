//! Guards f32 against f64 on the coarse wet-bed dam break (the paper's 1.0 m tank,
//! shipped case): to t = 0.156 s, the first of the paper's times, the bore front
//! (`front_x`, the farthest fluid above the downstream layer) must agree between the
//! two precisions within one particle spacing. The numbers are those of the
//! `verify precision` study's runs ([`energy::trace`]).

use sphlab_verification::energy;

fn run(precision: &str) -> energy::Trace {
    let value = format!("\"{precision}\"");
    let case = energy::case("coarse", &[("time.end", "0.156"), ("precision", &value)])
        .expect("shipped case is valid");
    energy::trace(&case, 0.156, 1).unwrap_or_else(|e| panic!("{precision} dam break failed: {e}"))
}

#[test]
fn f32_and_f64_agree_on_the_front_within_one_spacing() {
    let (single, double) = (run("f32"), run("f64"));
    let (a, b) = (
        single.at(0.156).expect("f32 sample"),
        double.at(0.156).expect("f64 sample"),
    );
    let dx = double.spacing;
    println!(
        "front at t = 0.156 s: f32 {:.5} m, f64 {:.5} m, difference {:.3} dx; \
         energy deviation f32 {:+.5} %, f64 {:+.5} %; {:.3e} vs {:.3e} pairs/s",
        a.front_x,
        b.front_x,
        (a.front_x - b.front_x).abs() / dx,
        a.deviation_percent,
        b.deviation_percent,
        single.pair_interactions_per_second,
        double.pair_interactions_per_second
    );
    assert!(b.front_x > 0.4, "the f64 front has not left the gate");
    assert!(
        (a.front_x - b.front_x).abs() <= dx,
        "fronts differ by {:.4} m, more than one spacing ({dx:.4} m)",
        (a.front_x - b.front_x).abs()
    );
}
