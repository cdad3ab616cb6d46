//! The 24 subtask orders of the kitchen's teleop recordings, which the dataset reproduces.

use crate::env::kitchen::{KitchenTask, Subtask};

use Subtask::{
    BottomBurner as B, HingeCabinet as H, Kettle as K, LightSwitch as L, Microwave as M,
    SlideCabinet as S, TopBurner as T,
};

/// The 24 subtask orders of the teleop recordings (docs/reference.md §1.7) with their .mjl
/// counts (for reference: the generator gives every order the same quota);
/// `microwave_bottomknob_switch_slide` merges the friday (28) and postcorl (20)
/// folders, and `friday_microwave_bottomknob_hinge_slide`, whose files are not visible in the
/// index, is given the typical 25.
pub const TELEOP_ORDERS: [([Subtask; 4], usize); 24] = [
    ([K, B, H, S], 26),
    ([K, B, L, S], 27),
    ([K, L, H, S], 20),
    ([K, T, B, S], 24),
    ([K, T, L, S], 19),
    ([M, B, H, S], 25),
    ([M, B, L, S], 48),
    ([M, K, B, H], 20),
    ([M, K, B, S], 29),
    ([M, K, H, S], 24),
    ([M, K, L, S], 19),
    ([M, K, T, H], 20),
    ([M, K, T, L], 22),
    ([M, T, B, H], 30),
    ([M, T, B, S], 21),
    ([T, B, H, S], 30),
    ([T, B, L, S], 27),
    ([K, B, L, H], 22),
    ([K, T, B, H], 20),
    ([K, T, B, L], 20),
    ([M, K, L, H], 20),
    ([M, L, H, S], 21),
    ([M, T, B, L], 22),
    ([M, T, L, H], 21),
];

/// An order's label, as the dataset's episodes carry it.
pub fn order_label(row: usize) -> String {
    KitchenTask(TELEOP_ORDERS[row].0.to_vec()).label()
}
