//! The fluid's energy budget: the accounts that the pair passes feed and the time
//! step integrates, and what each fluid–wall pair gives the walls.
//!
//! Nothing here depends on a boundary model. Pass B hands every fluid–wall pair's
//! forces to [`WallPower::add_pair`] (the forces exist only inside the pair loop, so
//! booking them there costs no second sweep over the wall pairs); a wall model that
//! adds a force ([`crate::boundary::BoundaryModel::wall_acceleration`]) or sets the
//! wall particles' state ([`crate::boundary::BoundaryModel::wall_pass`]) has its work
//! booked without writing any energy code. The implicit viscosity step books its own
//! wall terms the same way ([`WallPower::book`]).

use crate::physics::ChunkSums;
use crate::{Real, Vector};

/// The energy budget of the fluid at one time level \[J\] (per metre in 2-D).
///
/// The fluid's energy `kinetic + potential + thermal + lennard_jones` changes only by
/// the work done on it by the walls, so [`EnergyBudget::total`], that energy minus
/// `wall_work`, is conserved up to time-stepping and round-off error:
/// - every pair's pressure, artificial-viscosity and viscous forces heat each of its
///   two particles by half of the work they take from the pair's relative motion
///   (`−½ m_i a_ij · v_ij`, evaluated with the predicted velocities at `t^n` that the
///   forces themselves use), so fluid–fluid pairs only move energy between kinetic
///   and thermal;
/// - for a fluid–wall pair the fluid particle keeps its half; the wall particle's
///   half, and the work of the wall forces at the wall's own velocity (the lifted
///   gate), are `wall_work`; the Lennard-Jones force of Monaghan walls is
///   conservative and stores its work in `lennard_jones` instead of heat;
/// - thermal energy, Lennard-Jones potential and wall work are integrated with the
///   same predictor–corrector as the density; positions that an elastic reflection
///   or a periodic wrap moves are booked too (reflection as wall work, a wrap along
///   the body force as a shift of the potential datum).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyBudget {
    /// `Σ m |v|²/2` over fluid particles \[J\].
    pub kinetic: f64,
    /// `−Σ m F·x` (`Σ m g y` under gravity) over fluid particles, unwrapped across
    /// periodic axes \[J\].
    pub potential: f64,
    /// `Σ m u` over fluid particles \[J\].
    pub thermal: f64,
    /// Lennard-Jones potential of the fluid in the wall force of Monaghan walls,
    /// relative to t = 0 \[J\]; 0 for other boundary models.
    pub lennard_jones: f64,
    /// Work done on the fluid by the walls since t = 0 \[J\]: `moving_wall_work` plus
    /// the wall particles' share of the pair heating (and elastic reflections).
    pub wall_work: f64,
    /// The part of `wall_work` done at the walls' own velocity (the gate) \[J\].
    pub moving_wall_work: f64,
}

impl EnergyBudget {
    /// The conserved quantity: the fluid's energy minus the work walls did on it \[J\].
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential + self.thermal + self.lennard_jones - self.wall_work
    }

    /// `100 (total − initial total) / |initial total|` \[%\].
    pub fn deviation_percent(&self, initial: &Self) -> f64 {
        let e0 = initial.total();
        if e0 == 0.0 {
            return 0.0;
        }
        100.0 * (self.total() - e0) / e0.abs()
    }
}

/// Global energy accounts integrated by the predictor–corrector, in f64 whatever `T`
/// is: `[moving-wall work, wall exchange, Lennard-Jones]`.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct EnergyAccounts {
    rate: [f64; 3],
    half: [f64; 3],
    now: [f64; 3],
    /// Work of elastic reflections (Reflective walls) \[J\].
    reflection: f64,
    /// `Σ m F·(wrap shifts)`: the potential datum moved by periodic wraps \[J\].
    potential_offset: f64,
}

impl EnergyAccounts {
    /// Sets the accounts' rates from the chunks' sums of the wall power
    /// ([`ChunkSums::wall_rate`]), added in chunk order, so the same on any number of
    /// threads.
    pub(crate) fn set_rates<T: Real>(&mut self, sums: &[ChunkSums<T>]) {
        self.rate = sums.iter().fold([0.0; 3], |a, s| {
            let b = s.wall_rate;
            [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
        });
    }

    /// Integrates the accounts over one step as the predictor–corrector integrates
    /// the density: the corrector's `kick` and the predictor's half step `predict`
    /// \[s\].
    pub(crate) fn advance(&mut self, kick: f64, predict: f64) {
        for k in 0..3 {
            self.half[k] += self.rate[k] * kick;
            self.now[k] = self.half[k] + self.rate[k] * predict;
        }
    }

    /// Books what reflections and periodic wraps gave the fluid particles in the
    /// step: per particle `[reflection work, F·shift]` per unit mass, with `m` the
    /// masses (the first `events.len()` or fewer particles are the fluid's).
    pub(crate) fn book_events<T: Real>(&mut self, events: &[[T; 2]], m: &[T], n_fluid: usize) {
        for (e, m) in events.iter().zip(m).take(n_fluid) {
            let m = m.to_f64();
            self.reflection += m * e[0].to_f64();
            self.potential_offset += m * e[1].to_f64();
        }
    }

    /// The budget at the current time level, given the fluid's kinetic, potential
    /// (unwrapped by the accounts' datum shift here) and thermal energy \[J\].
    pub(crate) fn budget(&self, kinetic: f64, potential: f64, thermal: f64) -> EnergyBudget {
        EnergyBudget {
            kinetic,
            potential: potential + self.potential_offset,
            thermal,
            lennard_jones: self.now[2],
            wall_work: self.now[0] + self.now[1] + self.reflection,
            moving_wall_work: self.now[0],
        }
    }
}

/// What the walls give one fluid particle, per unit mass \[W/kg\], split the way the
/// energy budget books it (see [`EnergyBudget`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallPower<T> {
    /// `Σ_B a_iB · v_B`: the power of every wall-particle force (Lennard-Jones
    /// included) at the wall's own velocity; nonzero only at moving walls (the gate).
    pub moving: T,
    /// `Σ_B ½ a_iB · v_iB` over the pressure, artificial-viscosity and viscous forces:
    /// the wall particle's half of the pair's heating, which the wall keeps. Booked as
    /// work on the fluid so that the fluid's budget closes.
    pub exchange: T,
    /// `Σ_B −a_iB^LJ · v_iB`: the rate of change of the Lennard-Jones potential.
    pub lennard_jones: T,
}

/// The forces of one fluid–wall pair `(i, B)` per unit mass of `i`, as pass B
/// computed them, and the velocities they work at.
pub struct WallPair<T: Real, const D: usize> {
    /// The pressure and artificial-viscosity acceleration `i` loses to the pair
    /// (`dv_i/dt` gets `−pressure`) \[m/s²\].
    pub pressure: Vector<T, D>,
    /// The viscous acceleration of `i` by the pair \[m/s²\].
    pub viscous: Vector<T, D>,
    /// The wall model's own force on `i` (Lennard-Jones for Monaghan walls) \[m/s²\].
    pub wall_force: Vector<T, D>,
    /// The pressure half of `i`'s heating by the pair \[W/kg\].
    pub pressure_heating: T,
    /// The viscous half of `i`'s heating by the pair \[W/kg\].
    pub viscous_heating: T,
    /// `v_i − v_B` \[m/s\].
    pub v_ib: Vector<T, D>,
    /// The wall particle's velocity, its wall's \[m/s\].
    pub v_wall: Vector<T, D>,
}

impl<T: Real, const D: usize> WallPair<T, D> {
    /// The acceleration the pair gives `i`: `−pressure + viscous + wall_force`.
    #[inline(always)]
    pub fn acceleration(&self) -> Vector<T, D> {
        self.viscous - self.pressure + self.wall_force
    }
}

impl<T: Real> WallPower<T> {
    /// Adds one fluid–wall pair: the power of all its forces at the wall's velocity,
    /// the wall's half of the heating (the fluid keeps the other half in `du/dt`),
    /// and the work of the wall force against the relative motion, stored as
    /// Lennard-Jones potential.
    #[inline(always)]
    pub fn add_pair<const D: usize>(&mut self, pair: &WallPair<T, D>) {
        let dissipative = pair.viscous - pair.pressure;
        self.moving += (dissipative + pair.wall_force).dot(&pair.v_wall);
        self.exchange += pair.viscous_heating - pair.pressure_heating;
        self.lennard_jones -= pair.wall_force.dot(&pair.v_ib);
    }

    /// Adds the power of a particle of mass `m` to the rates `rate` \[W\] (moving,
    /// exchange, Lennard-Jones), in f64.
    #[inline(always)]
    pub fn book(&self, m: T, rate: &mut [f64; 3]) {
        let m = m.to_f64();
        rate[0] += m * self.moving.to_f64();
        rate[1] += m * self.exchange.to_f64();
        rate[2] += m * self.lennard_jones.to_f64();
    }
}
