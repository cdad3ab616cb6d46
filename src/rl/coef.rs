//! Auto-tuned coefficients (SAC's α, SiMPL's KL weights): a softplus-parameterised scalar
//! driven toward a target of the quantity it weighs, optionally only ever increasing.

use serde::{Deserialize, Serialize};

/// α = softplus(pre); loss = α · (target − measured), minimised by Adam on `pre`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AutoCoef {
    pre: f64,
    /// The value α drives the measured quantity toward (SAC: minus the target entropy, against
    /// log π; SiMPL: the target KL).
    pub target: f64,
    /// Adam's learning rate on the pre-softplus parameter.
    pub lr: f64,
    /// SiMPL's `allow_decrease = False`: gradients that would lower α are dropped.
    pub only_increase: bool,
    m: f64,
    v: f64,
    t: u64,
}

fn softplus(x: f64) -> f64 {
    if x > 30.0 { x } else { x.exp().ln_1p() }
}

fn inverse_softplus(y: f64) -> f64 {
    if y > 30.0 { y } else { y.exp_m1().ln() }
}

impl AutoCoef {
    /// A coefficient starting at `initial` (> 0) with this target, learning rate and direction
    /// rule.
    pub fn new(initial: f64, target: f64, lr: f64, only_increase: bool) -> Self {
        assert!(initial > 0.0, "a coefficient starts positive");
        AutoCoef {
            pre: inverse_softplus(initial),
            target,
            lr,
            only_increase,
            m: 0.0,
            v: 0.0,
            t: 0,
        }
    }

    /// The current α = softplus(pre).
    pub fn value(&self) -> f64 {
        softplus(self.pre)
    }

    /// One Adam step on the loss α · (target − measured).
    pub fn update(&mut self, measured: f64) {
        if !measured.is_finite() {
            return;
        }
        let sigmoid = 1.0 / (1.0 + (-self.pre).exp());
        let mut grad = (self.target - measured) * sigmoid;
        if self.only_increase {
            grad = grad.min(0.0);
        }
        self.t += 1;
        let (b1, b2) = (0.9, 0.999);
        self.m = b1 * self.m + (1.0 - b1) * grad;
        self.v = b2 * self.v + (1.0 - b2) * grad * grad;
        let m_hat = self.m / (1.0 - b1.powi(self.t as i32));
        let v_hat = self.v / (1.0 - b2.powi(self.t as i32));
        self.pre -= self.lr * m_hat / (v_hat.sqrt() + 1e-8);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_toward_the_target_and_respects_only_increase() {
        let mut a = AutoCoef::new(0.1, 1.0, 0.01, false);
        for _ in 0..200 {
            a.update(3.0); // measured above target: α grows
        }
        assert!(a.value() > 0.1);
        let high = a.value();
        for _ in 0..200 {
            a.update(0.0); // below target: α shrinks
        }
        assert!(a.value() < high);
        let mut b = AutoCoef::new(0.5, 1.0, 0.01, true);
        let mut last = b.value();
        for i in 0..400 {
            b.update(if i % 2 == 0 { 0.0 } else { 2.0 });
            assert!(b.value() >= last - 1e-12, "never decreases");
            last = b.value();
        }
        assert!((AutoCoef::new(0.05, 1.0, 0.1, false).value() - 0.05).abs() < 1e-12);
    }
}
