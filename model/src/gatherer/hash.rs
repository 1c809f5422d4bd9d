//! The hash that assigns a final-gather request to one of the photon gatherer's
//! [`FG_QUEUES`] queues (section 7.3.4; the chapter defers to its section 3.4.3, which the seed
//! does not include, so this is our definition, in docs/gatherer.md, "Hash").
//!
//! Requests whose hit points share a spatial cell of `2^HASH_SHIFT` position steps per axis go
//! to the same queue, so a drained queue serves gathers that read the same part of the photon
//! map. Cell `(cx, cy, cz)` maps to `(cx + 3 cy + 9 cz) mod 17`: neighbouring cells along any
//! axis land in different queues. Integer only; the RTL computes the same expression.

use crate::num::QPos;
use crate::params::{FG_QUEUES, HASH_SHIFT};

/// Queue index in `0..FG_QUEUES` of a final-gather request at hit point `y`.
pub fn queue_of(y: QPos) -> usize {
    let c = |v: u16| u32::from(v) >> HASH_SHIFT;
    ((c(y.x) + 3 * c(y.y) + 9 * c(y.z)) % FG_QUEUES as u32) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_share_a_queue_and_neighbours_do_not() {
        let at = |x, y, z| queue_of(QPos { x, y, z });
        let s = 1u16 << HASH_SHIFT;
        assert_eq!(at(0, 0, 0), at(s - 1, s - 1, s - 1));
        for (dx, dy, dz) in [(s, 0, 0), (0, s, 0), (0, 0, s)] {
            assert_ne!(at(0, 0, 0), at(dx, dy, dz));
        }
        assert!((0..=u16::MAX).step_by(97).all(|v| at(v, v, v) < FG_QUEUES));
    }
}
