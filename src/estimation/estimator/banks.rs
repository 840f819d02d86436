//! The two channels' banks, shared or split.
//!
//! The covariance recursion of a cell does not depend on the data, only on the steps
//! and the observation noise, so the east and north channels, observed at the same
//! stamps with the same noise, share each cell's covariance track: one bank with a
//! column per channel, half the cost. When they stop agreeing (different noise from an
//! input covariance, a sample gated on one channel only) the bank splits into one bank
//! per channel, bit-identical to what separate banks would have computed.

use crate::estimation::bank::{Bank, BankConfig, BankStep};
use crate::estimation::kalman::Innovation;

/// The channels' banks: one bank with a column per channel while the channels see
/// the same steps and noise (they share the covariance tracks, half the cost), one
/// bank each once they do not.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one value per estimator; boxing would cost a hop per step
pub(super) enum Banks {
    Shared(Box<Bank>),
    Split(Box<[Bank; 2]>),
}

impl Banks {
    pub(super) fn new(cfg: &BankConfig) -> Self {
        Banks::Shared(Box::new(Bank::with_columns(cfg.clone(), 2)))
    }

    pub(super) fn get(&self, k: usize) -> (&Bank, usize) {
        match self {
            Banks::Shared(b) => (b, k),
            Banks::Split(bs) => (&bs[k], 0),
        }
    }

    /// Channel `k`'s bank and its column, to change.
    pub(super) fn get_mut(&mut self, k: usize) -> (&mut Bank, usize) {
        match self {
            Banks::Shared(b) => (b, k),
            Banks::Split(bs) => (&mut bs[k], 0),
        }
    }

    fn split(&mut self) {
        if let Banks::Shared(b) = self {
            let mut v = b.split().into_iter();
            if let (Some(e), Some(n)) = (v.next(), v.next()) {
                *self = Banks::Split(Box::new([e, n]));
            }
        }
    }

    /// Steps both channels; per channel the selected innovation and whether it updated.
    pub(super) fn step(
        &mut self,
        dt_ns: i64,
        z: [f64; 2],
        r: [f64; 2],
        gate: f64,
    ) -> [(Innovation, bool); 2] {
        if let Banks::Shared(b) = self
            && r[0].to_bits() == r[1].to_bits()
        {
            match b.step(dt_ns, &z, r[0], gate) {
                Ok(BankStep::Updated { selected }) => {
                    return [(selected[0], true), (selected[1], true)];
                }
                Ok(BankStep::Gated { selected }) => {
                    return [(selected[0], false), (selected[1], false)];
                }
                Ok(BankStep::NeedsSplit) | Err(_) => {}
            }
        }
        self.split();
        let missing = (
            Innovation {
                nu: f64::NAN,
                s: f64::NAN,
            },
            false,
        );
        let Banks::Split(bs) = self else {
            return [missing; 2];
        };
        std::array::from_fn(|k| match bs[k].step(dt_ns, &z[k..=k], r[k], gate) {
            Ok(BankStep::Updated { selected }) => (selected[0], true),
            Ok(BankStep::Gated { selected }) => (selected[0], false),
            Ok(BankStep::NeedsSplit) | Err(_) => missing,
        })
    }

    pub(super) fn renormalise(&mut self) {
        match self {
            Banks::Shared(b) => b.renormalise(),
            Banks::Split(bs) => bs.iter_mut().for_each(Bank::renormalise),
        }
    }
}
