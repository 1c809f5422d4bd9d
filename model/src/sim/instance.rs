//! A child block inside a parent's cycle model, composed as the RTL composes it: the child is a
//! [`CycleModel`] with its own input and output word buffers; the parent drives the child's
//! inputs (from its own inputs or other children's outputs, through the child's port struct
//! declared with [`ports!`](crate::ports)), evaluates the children in the order the
//! combinational paths between them require, and clocks them all at its edge.

use super::CycleModel;

/// One instance of a child block (`u_fifo`, `u_cache`, ... in the RTL).
#[derive(Clone, Debug)]
pub struct Instance<M> {
    /// The child's model (its registers; parents may read them for reports).
    pub model: M,
    /// The child's input buffer, driven by the parent.
    pub inp: Vec<u32>,
    /// The child's outputs from the last [`Instance::eval`].
    pub out: Vec<u32>,
}

impl<M: CycleModel> Instance<M> {
    pub fn new(model: M) -> Self {
        let (i, o) = (model.ports().in_words(), model.ports().out_words());
        Instance {
            model,
            inp: vec![0; i],
            out: vec![0; o],
        }
    }

    /// The child's combinational outputs for its current inputs.
    #[inline]
    pub fn eval(&mut self) {
        self.model.eval(&self.inp, &mut self.out);
    }

    /// The clock edge with the child's current inputs.
    #[inline]
    pub fn tick(&mut self) {
        self.model.tick(&self.inp);
    }
}
