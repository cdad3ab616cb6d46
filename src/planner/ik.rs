//! Differential inverse kinematics as a small quadratic programme, solved with clarabel each
//! control step.
//!
//! The decision variables are the arm's joint velocities `q̇`. The cost tracks a desired
//! end-effector twist in a weighted least-squares sense, plus a small damping term so the
//! solution stays bounded near singularities (where the plain pseudo-inverse explodes), plus
//! an optional pull toward a comfortable posture in the null space. The constraints are boxes:
//! the joint velocity limits, and the joint position limits looked ahead one step
//! (`lower ≤ q + q̇·dt ≤ upper`), so the plan can never leave the limits whatever the target.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector, Vector6};

use super::kinematics::Chain;

/// Why a differential-IK step could not be solved.
#[derive(Debug, thiserror::Error)]
pub enum IkError {
    /// The joint vector's length differs from the chain's moving joints.
    #[error("IK: expected {expected} joint values, got {found}")]
    Dimension {
        /// Moving joints of the chain.
        expected: usize,
        /// Joint values given.
        found: usize,
    },
    /// Clarabel rejected the settings or the problem data.
    #[error("IK: clarabel setup failed: {0}")]
    Setup(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// The QP ended without a solution (clarabel's status, e.g. `MaxIterations`).
    #[error("IK: the QP did not solve (status {0})")]
    Unsolved(String),
}

/// Tunables of the differential IK.
#[derive(Debug, Clone, PartialEq)]
pub struct IkConfig {
    /// Weight of the damping term `‖q̇‖²` relative to the twist residual.
    pub damping: f64,
    /// Residual weights of (linear; angular) twist components: metres and radians are
    /// different units, so the trade-off between them has to be chosen.
    pub twist_weights: [f64; 6],
    /// Weight of the null-space posture pull.
    pub posture_weight: f64,
    /// Gain (1/s) of the posture pull.
    pub posture_gain: f64,
    /// Distance kept from each position limit (rad).
    pub limit_margin: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            damping: 1e-3,
            twist_weights: [1.0, 1.0, 1.0, 0.3, 0.3, 0.3],
            posture_weight: 2e-3,
            posture_gain: 1.0,
            limit_margin: 0.02,
        }
    }
}

/// Per-joint bounds used by the QP (position limits and velocity limit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointBounds {
    /// Lower position limit, in radians (metres for a prismatic joint).
    pub lower: f64,
    /// Upper position limit, in radians (metres for a prismatic joint).
    pub upper: f64,
    /// Largest speed, in rad/s (m/s for a prismatic joint).
    pub velocity: f64,
}

/// One solved step, with the exact bounds the QP enforced (so callers can audit them).
#[derive(Debug, Clone, PartialEq)]
pub struct IkStep {
    /// The joint values the step was solved from.
    pub q: Vec<f64>,
    /// The solved joint velocities, clamped into `[qdot_lower, qdot_upper]`.
    pub qdot: Vec<f64>,
    /// Per joint, the lower velocity bound the QP enforced.
    pub qdot_lower: Vec<f64>,
    /// Per joint, the upper velocity bound the QP enforced.
    pub qdot_upper: Vec<f64>,
    /// The step's duration, in seconds.
    pub dt: f64,
}

impl IkStep {
    /// The joint values after the step: `q + qdot · dt`.
    pub fn q_next(&self) -> Vec<f64> {
        self.q
            .iter()
            .zip(&self.qdot)
            .map(|(q, v)| q + v * self.dt)
            .collect()
    }
}

/// The differential IK for one serial chain.
#[derive(Debug, Clone)]
pub struct DiffIk {
    /// The serial chain being driven (the Panda arm, base to end effector).
    pub chain: Chain,
    /// Per moving joint, the bounds the QP enforces.
    pub bounds: Vec<JointBounds>,
    /// Weights and margins of the QP.
    pub config: IkConfig,
}

impl DiffIk {
    /// Bounds default to the chain's URDF limits; callers may tighten them (e.g. to the
    /// env's position clipping) through `bounds`.
    pub fn new(chain: Chain, config: IkConfig) -> Self {
        let bounds = chain
            .actuated()
            .map(|j| JointBounds {
                lower: j.lower,
                upper: j.upper,
                velocity: j.velocity,
            })
            .collect();
        DiffIk {
            chain,
            bounds,
            config,
        }
    }

    /// Velocity box that keeps `q + q̇·dt` inside the margins and `|q̇|` under the limit.
    /// If `q` is already outside the margin, the box still allows moving back (and never
    /// becomes empty).
    fn velocity_box(&self, q: &[f64], dt: f64, fraction: f64) -> (Vec<f64>, Vec<f64>) {
        let m = self.config.limit_margin;
        self.bounds
            .iter()
            .zip(q)
            .map(|(b, &qi)| {
                let v = b.velocity * fraction.clamp(0.0, 1.0);
                let hi = ((b.upper - m - qi) / dt).min(v);
                let lo = ((b.lower + m - qi) / dt).max(-v);
                let hi = hi.max(-v);
                let lo = lo.min(v);
                if lo <= hi {
                    (lo, hi)
                } else {
                    let mid = 0.5 * (lo + hi);
                    (mid, mid)
                }
            })
            .unzip()
    }

    /// Solves for `q̇` tracking `twist` (world frame; linear then angular) from `q`, with an
    /// optional posture the null space is pulled toward, using `velocity_fraction` (≤ 1) of
    /// the velocity limits.
    pub fn solve(
        &self,
        q: &[f64],
        twist: &Vector6<f64>,
        dt: f64,
        posture: Option<&[f64]>,
        velocity_fraction: f64,
    ) -> Result<IkStep, IkError> {
        let n = self.chain.dof();
        if q.len() != n {
            return Err(IkError::Dimension {
                expected: n,
                found: q.len(),
            });
        }
        let jac = self.chain.jacobian_world(q);
        let w = Vector6::from(self.config.twist_weights);
        let jw = DMatrix::from_fn(6, n, |r, c| jac[(r, c)] * w[r]);
        let mut p = jac.transpose() * &jw;
        let mut c: DVector<f64> = -(jw.transpose() * twist);
        let reg = self.config.damping + posture.map_or(0.0, |_| self.config.posture_weight);
        for i in 0..n {
            p[(i, i)] += reg;
        }
        if let Some(home) = posture {
            for i in 0..n {
                c[i] -= self.config.posture_weight * self.config.posture_gain * (home[i] - q[i]);
            }
        }
        // Clarabel takes the upper triangle of P, column-major.
        let mut colptr = vec![0];
        let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
        for col in 0..n {
            for row in 0..=col {
                rowval.push(row);
                nzval.push(p[(row, col)]);
            }
            colptr.push(rowval.len());
        }
        let pm = CscMatrix::new(n, n, colptr, rowval, nzval);
        // A = [I; -I], b = [hi; -lo]:  A q̇ + s = b, s ≥ 0.
        let mut a_colptr = vec![0];
        let (mut a_row, mut a_val) = (Vec::new(), Vec::new());
        for col in 0..n {
            a_row.extend([col, n + col]);
            a_val.extend([1.0, -1.0]);
            a_colptr.push(a_row.len());
        }
        let am = CscMatrix::new(2 * n, n, a_colptr, a_row, a_val);
        let (lo, hi) = self.velocity_box(q, dt, velocity_fraction);
        let b: Vec<f64> = hi.iter().copied().chain(lo.iter().map(|v| -v)).collect();
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(100)
            .build()
            .map_err(|e| IkError::Setup(e.into()))?;
        let cones = [SupportedConeT::NonnegativeConeT(2 * n)];
        let mut solver = DefaultSolver::new(&pm, c.as_slice(), &am, &b, &cones, settings)
            .map_err(|e| IkError::Setup(e.into()))?;
        solver.solve();
        let status = solver.solution.status;
        if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(IkError::Unsolved(format!("{status:?}")));
        }
        // Interior-point solutions sit within solver tolerance of the box: clamp so the
        // limits hold exactly.
        let qdot = solver
            .solution
            .x
            .iter()
            .zip(lo.iter().zip(&hi))
            .map(|(&v, (&l, &h))| v.clamp(l, h))
            .collect();
        Ok(IkStep {
            q: q.to_vec(),
            qdot,
            qdot_lower: lo,
            qdot_upper: hi,
            dt,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn ik() -> DiffIk {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("mjcf/kitchen/panda.urdf");
        let chain = Chain::from_urdf(&path, "panda0_link0", "end_effector").unwrap();
        DiffIk::new(chain, IkConfig::default())
    }

    #[test]
    fn small_twist_is_tracked_and_huge_twist_respects_limits() {
        let ik = ik();
        let q = [0.1, -1.2, 1.5, -2.2, 0.3, 0.8, 1.4];
        let twist = Vector6::new(0.05, -0.02, 0.03, 0.0, 0.0, 0.0);
        let step = ik.solve(&q, &twist, 0.08, None, 1.0).unwrap();
        let achieved = ik.chain.jacobian_world(&q) * DVector::from_vec(step.qdot.clone());
        for r in 0..3 {
            assert!((achieved[r] - twist[r]).abs() < 5e-3, "row {r}: {achieved}");
        }
        let huge = Vector6::new(50.0, 0.0, -50.0, 10.0, 0.0, 0.0);
        let step = ik.solve(&q, &huge, 0.08, None, 1.0).unwrap();
        for ((v, b), qi) in step.qdot.iter().zip(&ik.bounds).zip(step.q_next()) {
            assert!(v.abs() <= b.velocity + 1e-12);
            assert!(qi >= b.lower && qi <= b.upper);
        }
    }
}
