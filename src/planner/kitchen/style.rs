//! The simulated operator's style: how fast it moves, how its speed, grasps and timing vary,
//! how it tremors, and how it compensates the arm's lag, with the checks a config must pass.

use serde::{Deserialize, Serialize};

use crate::config::InvalidField;

/// How the simulated operator varies; every range is sampled per trajectory or per move.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TeleopStyle {
    /// Per-trajectory speed factor range (multiplies the nominal speeds).
    pub speed: [f64; 2],
    /// Nominal mean end-effector speed (m/s) and rotation speed (rad/s) of a move near
    /// contact; free moves (to the pre-approach point, retreats, back to the start
    /// posture), far from contact, are `free_speed` times faster.
    pub linear_speed: f64,
    /// Nominal rotation speed of a move near contact, in rad/s.
    pub angular_speed: f64,
    /// How many times faster than the nominal speeds free moves go.
    pub free_speed: f64,
    /// Free moves speed up over this fraction of their time, cruise, and slow down over as
    /// much, at the peak speed a minimum-jerk move of the same mean speed would reach (0:
    /// minimum jerk instead; at most 0.5).
    pub free_ramp: f64,
    /// Speed factor of the moves near or in contact (engaging, carrying, turning, pulling),
    /// on top of each move's own slow-down.
    pub contact_speed: f64,
    /// Tremor amplitude per axis (m), from a few sinusoids in `tremor_band` (Hz).
    pub tremor: f64,
    /// Frequency range of the tremor sinusoids, in Hz.
    pub tremor_band: [f64; 2],
    /// Probability of an overshoot-and-correct on an approach, and its size (m).
    pub correction_probability: f64,
    /// Largest sideways miss, off the line to the engage point, before the correction, in metres.
    pub correction_size: f64,
    /// Longest pause (steps) after engaging, releasing and between subtasks.
    pub max_pause: usize,
    /// Fraction of the servo tracking error added back to the command: the servos lag and
    /// sag under gravity, and an operator watching the arm compensates.
    pub lag_compensation: f64,
    /// Integral gain (per step) on the real end effector's position error, and the largest
    /// correction it may build up (m): removes the steady gravity sag a joint-space plan
    /// cannot see, as an operator's eye does.
    pub integral_gain: f64,
    /// Largest correction the integral term may build up, in metres.
    pub integral_limit: f64,
    /// Fraction of the Panda velocity limits the plan may use (an operator is not a robot
    /// at full speed; the env's action scale is also only 2 rad/s).
    pub velocity_fraction: f64,
    /// Largest joint lag (rad) of the real arm behind the plan, in a careful move (engaging,
    /// carrying, pulling a door), before the operator waits: the script's clock stops until
    /// the arm catches up, so the hand reaches the handle where the plan thinks it is and a
    /// servo lagging under load does not pull the plan off it. Free moves lag more,
    /// harmlessly, and are not held; their lag is waited out when the next careful move
    /// begins.
    pub wait_lag: f64,
    /// Largest joint lag (rad) with which a careful move that follows a free move may begin
    /// (held up to `max_wait` steps too): a fast free move ends
    /// with the real arm behind the plan, and an engage that starts then sweeps the hand
    /// sideways into the handle or lever (the light switch after a knob was pushed the
    /// wrong way so).
    pub settle_lag: f64,
    /// Most steps one move waits for the arm (either lag above) before the script goes on
    /// regardless.
    pub max_wait: usize,
    /// Steps (range, sampled per script) the operator keeps turning, pulling or pushing
    /// after the subtask is done before letting go (a reaction time of 0.16-0.4 s at
    /// 12.5 Hz); the rest of that stroke is skipped.
    pub follow_through: [usize; 2],
}

impl Default for TeleopStyle {
    fn default() -> Self {
        TeleopStyle {
            speed: [0.8, 1.25],
            linear_speed: 0.25,
            angular_speed: 0.9,
            free_speed: 1.8,
            free_ramp: 0.3,
            contact_speed: 1.0,
            tremor: 0.0015,
            tremor_band: [0.7, 3.0],
            correction_probability: 0.2,
            correction_size: 0.02,
            max_pause: 1,
            lag_compensation: 0.7,
            integral_gain: 0.3,
            integral_limit: 0.06,
            velocity_fraction: 0.7,
            wait_lag: 0.2,
            settle_lag: 0.05,
            max_wait: 8,
            follow_through: [2, 5],
        }
    }
}

impl TeleopStyle {
    /// The first field out of range, named.
    pub fn validate(&self) -> Result<(), InvalidField> {
        let range = |name: &str, [lo, hi]: [f64; 2]| {
            if lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi {
                Ok(())
            } else {
                Err(InvalidField::new(
                    name,
                    format!("needs 0 < low <= high, found [{lo}, {hi}]"),
                ))
            }
        };
        range("speed", self.speed)?;
        range("tremor_band", self.tremor_band)?;
        // (field, value, whether it must be above zero rather than at least zero)
        let bounded = [
            ("linear_speed", self.linear_speed, true),
            ("angular_speed", self.angular_speed, true),
            ("free_speed", self.free_speed, true),
            ("contact_speed", self.contact_speed, true),
            ("velocity_fraction", self.velocity_fraction, true),
            ("wait_lag", self.wait_lag, true),
            ("settle_lag", self.settle_lag, true),
            ("tremor", self.tremor, false),
            ("correction_size", self.correction_size, false),
            ("lag_compensation", self.lag_compensation, false),
            ("integral_gain", self.integral_gain, false),
            ("integral_limit", self.integral_limit, false),
        ];
        for (name, v, strict) in bounded {
            if !v.is_finite() || v < 0.0 || (strict && v == 0.0) {
                let need = if strict {
                    "positive"
                } else {
                    "finite and >= 0"
                };
                return Err(InvalidField::new(
                    name,
                    format!("must be {need}, found {v}"),
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.correction_probability) {
            return Err(InvalidField::new(
                "correction_probability",
                format!("must be in [0, 1], found {}", self.correction_probability),
            ));
        }
        if self.velocity_fraction > 1.0 {
            return Err(InvalidField::new(
                "velocity_fraction",
                format!(
                    "must be at most 1 (the Panda limits), found {}",
                    self.velocity_fraction
                ),
            ));
        }
        if !(0.0..=0.5).contains(&self.free_ramp) {
            return Err(InvalidField::new(
                "free_ramp",
                format!(
                    "must be in [0, 0.5] (0: minimum jerk), found {}",
                    self.free_ramp
                ),
            ));
        }
        let [lo, hi] = self.follow_through;
        if lo > hi {
            return Err(InvalidField::new(
                "follow_through",
                format!("need low <= high, found [{lo}, {hi}]"),
            ));
        }
        Ok(())
    }
}
