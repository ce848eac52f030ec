//! A short smoke run of the solver (development aid, not part of the test suite).
use sphlab::boundary::{Morris1997, WallParams};
use sphlab::eos::{Stiffness, Tait};
use sphlab::kernel::CubicSpline;
use sphlab::physics::{ArtificialViscosity, Physics};
use sphlab::scene::{Gate, TankLayout};
use sphlab::solver::{Parallelism, Solver, TimeStepping};
use sphlab::viscosity::Viscosity;
use sphlab::Vector;

fn main() {
    let n: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(35.0);
    let tend: f64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.1);
    let hh = 0.15;
    let dx = hh / n;
    let g = 9.81;
    let eos = Tait {
        rho0: 1000.0f64,
        gamma: 7.0,
        stiffness: Stiffness::Depth {
            scale: 200.0 * 1000.0 * g / 7.0,
            surface: hh,
            min_depth: 0.05 * hh,
        },
    };
    let layout = TankLayout {
        dx,
        smoothing_ratio: 1.3,
        length: 1.5,
        height: 0.3,
        width: 0.1,
        depth: hh,
        gate: Some(Gate {
            x: 0.38,
            layer_depth: 0.018,
            speed: 1.5,
        }),
    };
    let scene = layout.build::<f64, 2, CubicSpline, Morris1997>(&eos, g);
    println!(
        "fluid {} boundary {}",
        scene.particles.n_fluid,
        scene.particles.n_boundary()
    );
    let physics = Physics {
        eos,
        mu: 3.2e-3,
        body_force: Vector::<f64, 2>::new(0.0, -g),
        av: ArtificialViscosity {
            alpha: 1.0,
            beta: 1.0,
            epsilon: 0.1,
        },
        walls: WallParams {
            lj_strength: 5.0 * g * hh,
            lj_r0: dx,
            beta_max: 1.5,
        },
    };
    let mut s: Solver<f64, 2, CubicSpline, Morris1997> = Solver::new(
        scene.particles,
        scene.walls,
        physics,
        Viscosity::Tensor,
        TimeStepping {
            cfl: 0.25,
            fixed: None,
        },
        Parallelism::new(2).unwrap(),
    );
    s.container = Some(scene.container);
    let t0 = std::time::Instant::now();
    while s.time < tend {
        if let Err(e) = s.step(tend) {
            println!("{e}");
            break;
        }
        if s.steps % 500 == 0 {
            let (k, p) = s.mechanical_energy();
            println!(
                "t={:.4} dt={:.3e} {:?} ke={k:.4} pe={p:.4} leaked={}",
                s.time,
                s.last_dt.0,
                s.last_dt.1,
                s.leaked_particles()
            );
        }
    }
    let el = t0.elapsed().as_secs_f64();
    let n = s.particles.len() as f64;
    println!(
        "steps {} wall {el:.2}s  {:.3} M particle-steps/s, {:.1} M pairs/s, nbrs/particle {:.1}",
        s.steps,
        n * s.steps as f64 / el / 1e6,
        s.pair_interactions as f64 / el / 1e6,
        s.pair_interactions as f64 / s.steps as f64 / n
    );
    let maxx = (0..s.particles.n_fluid)
        .filter(|&i| s.particles.x[i][1] > 0.03)
        .map(|i| s.particles.x[i][0])
        .fold(0.0, f64::max);
    println!("front {maxx:.4} leaked {}", s.leaked_particles());
}
