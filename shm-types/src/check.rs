//! What the learner checks of every payload before it touches the replay buffer or a counter
//! (docs/design.md, "What the learner admits"): a payload is the sender's word, and a remote
//! sender may be anyone who reaches the port.

/// Why a transition batch or an episode summary was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, thiserror::Error)]
pub enum Rejection {
    /// More transitions than a batch holds.
    #[error("count beyond the batch's capacity")]
    Count,
    /// A NaN or an infinity.
    #[error("a non-finite value")]
    NonFinite,
    /// A finite value no simulator state, action or reward reaches.
    #[error("a value outside the simulator's bounds")]
    OutOfRange,
    /// A flag (terminal, collided) that is neither 0 nor 1.
    #[error("a flag neither 0 nor 1")]
    Flag,
    /// An actor id beyond the run's actors.
    #[error("an actor id the run did not start")]
    Actor,
    /// A sequence number beyond the flow-control window: it would push a real sender's
    /// counter past batches still on their way.
    #[error("a sequence number beyond the window")]
    Sequence,
    /// An actor process that the other transport carries: local and remote senders never
    /// share a counter.
    #[error("an actor process the other transport carries")]
    Transport,
    /// An episode summary whose process never delivered the transitions it claims.
    #[error("an episode summary without its transitions")]
    Unbacked,
}

impl Rejection {
    /// Every cause, in the order `learner.json` lists them.
    pub const ALL: [Rejection; 8] = [
        Rejection::Count,
        Rejection::NonFinite,
        Rejection::OutOfRange,
        Rejection::Flag,
        Rejection::Actor,
        Rejection::Sequence,
        Rejection::Transport,
        Rejection::Unbacked,
    ];

    /// Its name in `learner.json`.
    pub fn name(self) -> &'static str {
        match self {
            Rejection::Count => "count",
            Rejection::NonFinite => "non_finite",
            Rejection::OutOfRange => "out_of_range",
            Rejection::Flag => "flag",
            Rejection::Actor => "actor",
            Rejection::Sequence => "sequence",
            Rejection::Transport => "transport",
            Rejection::Unbacked => "unbacked",
        }
    }
}

/// The largest magnitude of an observation entry: the state holds angles (rad), normalised
/// velocities and positions (m) of a 2 m arm, all far below it.
pub const MAX_OBS: f32 = 1e3;
/// The largest magnitude of a reward: the per-step penalties (docs/design.md §3) stay far below.
pub const MAX_REWARD: f32 = 1e6;
/// The largest magnitude of a distance or return in an episode summary.
pub const MAX_SUMMARY: f64 = 1e9;

fn value(x: f32, bound: f32) -> Result<(), Rejection> {
    if !x.is_finite() {
        Err(Rejection::NonFinite)
    } else if x.abs() > bound {
        Err(Rejection::OutOfRange)
    } else {
        Ok(())
    }
}

fn flag(x: u32) -> Result<(), Rejection> {
    if x > 1 { Err(Rejection::Flag) } else { Ok(()) }
}

/// A transition is one the simulator could have made: every value finite and within bounds
/// (actions within [-1, 1]), the terminal flag 0 or 1; otherwise the field at fault (`obs`,
/// `action`, `reward`, `next_obs`, `terminal`) and why. Live batches and replay files given to
/// `--init-replay` are held to the same.
pub fn transition(
    obs: &[f32],
    act: &[f32],
    reward: f32,
    next_obs: &[f32],
    terminal: u32,
) -> Result<(), (&'static str, Rejection)> {
    let at = |field| move |r| (field, r);
    obs.iter().try_for_each(|&x| value(x, MAX_OBS)).map_err(at("obs"))?;
    act.iter().try_for_each(|&x| value(x, 1.0)).map_err(at("action"))?;
    value(reward, MAX_REWARD).map_err(at("reward"))?;
    next_obs.iter().try_for_each(|&x| value(x, MAX_OBS)).map_err(at("next_obs"))?;
    flag(terminal).map_err(at("terminal"))
}

impl crate::TransitionBatch {
    /// Its transitions are ones the simulator could have made ([`transition`]), and no more of
    /// them than a batch holds.
    pub fn check(&self) -> Result<(), Rejection> {
        let n = self.count as usize;
        if n > crate::BATCH {
            return Err(Rejection::Count);
        }
        for t in &self.transitions[..n] {
            transition(&t.obs, &t.act, t.reward, &t.next_obs, t.terminal).map_err(|(_, r)| r)?;
        }
        Ok(())
    }
}

impl crate::EpisodeSummary {
    /// Its figures are finite and within bounds, its flags 0 or 1, its steps within `max_steps`.
    pub fn check(&self, max_steps: u64) -> Result<(), Rejection> {
        flag(self.hit_obstacle)?;
        flag(self.hit_floor)?;
        // An episode without an obstacle has an infinite clearance.
        let clearance = if self.min_clearance == f64::INFINITY { 0.0 } else { self.min_clearance };
        for x in [self.ret, self.final_distance, self.min_distance, clearance] {
            if !x.is_finite() {
                return Err(Rejection::NonFinite);
            }
            if x.abs() > MAX_SUMMARY {
                return Err(Rejection::OutOfRange);
            }
        }
        if self.steps > max_steps {
            return Err(Rejection::OutOfRange);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EpisodeSummary, TransitionBatch};

    fn batch() -> TransitionBatch {
        let mut b = TransitionBatch { count: 3, ..TransitionBatch::default() };
        for t in &mut b.transitions[..3] {
            t.obs[0] = 0.5;
            t.act[0] = -1.0;
            t.reward = -2.0;
            t.terminal = 1;
        }
        b
    }

    #[test]
    fn a_batch_is_refused_for_any_one_bad_value_in_its_count() {
        assert_eq!(batch().check(), Ok(()));
        type Spoil = fn(&mut TransitionBatch);
        let cases: [(Spoil, Rejection); 7] = [
            (|b| b.transitions[2].obs[23] = f32::NAN, Rejection::NonFinite),
            (|b| b.transitions[1].next_obs[5] = f32::INFINITY, Rejection::NonFinite),
            (|b| b.transitions[0].reward = f32::NAN, Rejection::NonFinite),
            (|b| b.transitions[0].act[5] = 1.0001, Rejection::OutOfRange),
            (|b| b.transitions[2].obs[0] = 1e30, Rejection::OutOfRange),
            (|b| b.transitions[1].terminal = 2, Rejection::Flag),
            (|b| b.count = crate::BATCH as u32 + 1, Rejection::Count),
        ];
        for (spoil, why) in cases {
            let mut b = batch();
            spoil(&mut b);
            assert_eq!(b.check(), Err(why));
        }
        // Beyond the count nothing is read.
        let mut b = batch();
        b.transitions[3].reward = f32::NAN;
        assert_eq!(b.check(), Ok(()));
    }

    #[test]
    fn an_episode_summary_is_refused_for_a_bad_figure() {
        let good = EpisodeSummary { steps: 360, ret: -50.0, ..EpisodeSummary::default() };
        assert_eq!(good.check(360), Ok(()));
        assert_eq!(EpisodeSummary { ret: f64::NAN, ..good }.check(360), Err(Rejection::NonFinite));
        assert_eq!(EpisodeSummary { steps: 361, ..good }.check(360), Err(Rejection::OutOfRange));
        assert_eq!(EpisodeSummary { hit_floor: 7, ..good }.check(360), Err(Rejection::Flag));
        let clear = EpisodeSummary { min_clearance: f64::INFINITY, ..good };
        assert_eq!(clear.check(360), Ok(()), "no obstacle: an infinite clearance");
        let minus = EpisodeSummary { min_clearance: f64::NEG_INFINITY, ..good };
        assert_eq!(minus.check(360), Err(Rejection::NonFinite));
        let far = EpisodeSummary { min_clearance: 1e12, ..good };
        assert_eq!(far.check(360), Err(Rejection::OutOfRange));
    }
}

#[cfg(test)]
mod properties {
    use super::*;
    use crate::{ACT, BATCH, OBS, TransitionBatch};
    use proptest::prelude::*;

    /// Mostly what an actor sends, now and then any bits at all (NaNs, infinities, subnormals,
    /// huge values), so that admitted and refused batches both come up.
    fn any_f32() -> impl Strategy<Value = f32> {
        prop_oneof![200 => -1.0f32..=1.0, 1 => any::<u32>().prop_map(f32::from_bits)]
    }

    fn any_batch() -> impl Strategy<Value = TransitionBatch> {
        let transition = (
            proptest::collection::vec(any_f32(), 2 * OBS + ACT + 1),
            prop_oneof![10 => Just(0u32), 10 => Just(1), 1 => any::<u32>()],
        );
        (
            proptest::collection::vec(transition, 1..8),
            prop_oneof![20 => 0u32..=BATCH as u32, 1 => any::<u32>()],
        )
            .prop_map(|(ts, count)| {
                let mut b = TransitionBatch { count, ..TransitionBatch::default() };
                for (k, t) in b.transitions.iter_mut().enumerate() {
                    let (v, terminal) = &ts[k % ts.len()];
                    t.obs.copy_from_slice(&v[..OBS]);
                    t.next_obs.copy_from_slice(&v[OBS..2 * OBS]);
                    t.act.copy_from_slice(&v[2 * OBS..2 * OBS + ACT]);
                    t.reward = v[2 * OBS + ACT];
                    t.terminal = *terminal;
                }
                b
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn an_admitted_batch_holds_only_finite_bounded_values(b in any_batch()) {
            if b.check().is_ok() {
                for t in &b.transitions[..b.count as usize] {
                    prop_assert!(t.obs.iter().chain(&t.next_obs).all(|x| x.is_finite() && x.abs() <= MAX_OBS));
                    prop_assert!(t.act.iter().all(|x| (-1.0..=1.0).contains(x)));
                    prop_assert!(t.reward.is_finite() && t.reward.abs() <= MAX_REWARD);
                    prop_assert!(t.terminal <= 1);
                }
            }
        }
    }
}
