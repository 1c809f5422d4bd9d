//! Proptest strategies for valid packets of every type (seed Tables 7.2-7.6) and each packet's
//! expected leaves, (path, value) in the order of the chapter's table.

use crate::harness::HW;
use pm_model::controller::packets::{CausticRequest, FgRay, GatherRequest, IsRavgRequest};
use pm_model::gatherer::packets::{CausticResult, FgResult, GatherResult, IsRavgResult};
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::packet::{encode, Packet, PacketBits, PartialBrdf, PixelOffset, Rgb16};
use pm_model::ray_caster::packets::{EyeResult, FgHit};
use proptest::prelude::*;

fn fp16_nonneg() -> impl Strategy<Value = Fp16> {
    prop_oneof![
        4 => 0u16..=0x7c00,
        1 => prop::sample::select(vec![0x0000u16, 0x0001, 0x03ff, 0x0400, 0x3c00, 0x7bff, 0x7c00]),
    ]
    .prop_map(Fp16::from_bits)
}

fn rgb16() -> impl Strategy<Value = Rgb16> {
    (fp16_nonneg(), fp16_nonneg(), fp16_nonneg()).prop_map(|(r, g, b)| Rgb16 { r, g, b })
}

fn qpos() -> impl Strategy<Value = QPos> {
    any::<(u16, u16, u16)>().prop_map(|(x, y, z)| QPos { x, y, z })
}

fn qdir() -> impl Strategy<Value = QDir> {
    any::<(u16, u16)>().prop_map(|(theta, phi)| QDir { theta, phi })
}

fn pixel() -> impl Strategy<Value = PixelOffset> {
    (0u8..16, 0u8..16).prop_map(|(xo, yo)| PixelOffset { xo, yo })
}

fn brdf16() -> impl Strategy<Value = PartialBrdf> {
    (qdir(), rgb16()).prop_map(|(n, f_d)| PartialBrdf { n, f_d })
}

/// (path, value) of every leaf, built in table order.
#[derive(Default)]
pub(crate) struct Leaves(pub(crate) Vec<(String, u64)>);

impl Leaves {
    fn u(mut self, path: &str, v: u64) -> Self {
        self.0.push((path.to_string(), v));
        self
    }
    fn ofs(self, o: PixelOffset) -> Self {
        self.u("xo_yo.xo", o.xo.into()).u("xo_yo.yo", o.yo.into())
    }
    fn pos(self, n: &str, p: QPos) -> Self {
        self.u(&format!("{n}.x"), p.x.into())
            .u(&format!("{n}.y"), p.y.into())
            .u(&format!("{n}.z"), p.z.into())
    }
    fn dir(self, n: &str, d: QDir) -> Self {
        self.u(&format!("{n}.theta"), d.theta.into())
            .u(&format!("{n}.phi"), d.phi.into())
    }
    fn f16(self, n: &str, f: Fp16) -> Self {
        self.u(n, f.to_bits().into())
    }
    fn rgb(self, n: &str, c: Rgb16) -> Self {
        self.f16(&format!("{n}.r"), c.r)
            .f16(&format!("{n}.g"), c.g)
            .f16(&format!("{n}.b"), c.b)
    }
    fn brdf(self, n: &str, b: PartialBrdf) -> Self {
        self.dir(&format!("{n}.n"), b.n)
            .rgb(&format!("{n}.f_d"), b.f_d)
    }
}

/// What the tests know about each packet type.
pub(crate) trait Spec: Packet {
    fn valid() -> BoxedStrategy<Self>;
    /// Every leaf's value, in the order of the chapter's table.
    fn expected(&self) -> Leaves;
    fn ofs_mut(&mut self) -> &mut PixelOffset;
}

impl Spec for EyeResult {
    fn valid() -> BoxedStrategy<Self> {
        (
            any::<bool>(),
            pixel(),
            any::<bool>(),
            qpos(),
            qdir(),
            qdir(),
            rgb16(),
            rgb16(),
            brdf16(),
        )
            .prop_map(
                |(tag, ofs, hit, x, n, omega_o, w_acc, l_direct, f_p)| EyeResult {
                    tag,
                    ofs,
                    hit,
                    x,
                    n,
                    omega_o,
                    w_acc,
                    l_direct,
                    f_p,
                },
            )
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .ofs(self.ofs)
            .u("flags.hit", self.hit.into())
            .u("flags.reserved", 0)
            .pos("x", self.x)
            .dir("n", self.n)
            .dir("omega_o", self.omega_o)
            .rgb("w_acc", self.w_acc)
            .rgb("l_direct", self.l_direct)
            .brdf("f_p", self.f_p)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for FgHit {
    fn valid() -> BoxedStrategy<Self> {
        (
            any::<bool>(),
            pixel(),
            any::<bool>(),
            qpos(),
            rgb16(),
            fp16_nonneg(),
            brdf16(),
        )
            .prop_map(|(tag, ofs, hit, y, w_acc, w_ic, f_p)| FgHit {
                tag,
                ofs,
                hit,
                y,
                w_acc,
                w_ic,
                f_p,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .ofs(self.ofs)
            .u("hit", self.hit.into())
            .pos("y", self.y)
            .rgb("w_acc", self.w_acc)
            .f16("w_ic", self.w_ic)
            .brdf("f_p", self.f_p)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for CausticRequest {
    fn valid() -> BoxedStrategy<Self> {
        (any::<bool>(), pixel(), qpos(), qdir(), rgb16(), brdf16())
            .prop_map(|(tag, ofs, x, omega_o, w_acc, f_p)| CausticRequest {
                tag,
                ofs,
                x,
                omega_o,
                w_acc,
                f_p,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 0)
            .ofs(self.ofs)
            .pos("x", self.x)
            .dir("omega_o", self.omega_o)
            .rgb("w_acc", self.w_acc)
            .brdf("f_p", self.f_p)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for IsRavgRequest {
    fn valid() -> BoxedStrategy<Self> {
        (any::<bool>(), pixel(), qpos(), qdir())
            .prop_map(|(tag, ofs, x, n)| IsRavgRequest { tag, ofs, x, n })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 1)
            .ofs(self.ofs)
            .pos("x", self.x)
            .dir("n", self.n)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for FgRay {
    fn valid() -> BoxedStrategy<Self> {
        (
            any::<bool>(),
            pixel(),
            qpos(),
            qdir(),
            rgb16(),
            fp16_nonneg(),
        )
            .prop_map(|(tag, ofs, x, omega_i, w_acc, w_ic)| FgRay {
                tag,
                ofs,
                x,
                omega_i,
                w_acc,
                w_ic,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .ofs(self.ofs)
            .pos("x", self.x)
            .dir("omega_i", self.omega_i)
            .rgb("w_acc", self.w_acc)
            .f16("w_ic", self.w_ic)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for FgResult {
    fn valid() -> BoxedStrategy<Self> {
        (any::<bool>(), pixel(), rgb16(), rgb16())
            .prop_map(|(tag, ofs, fp_part, e_part)| FgResult {
                tag,
                ofs,
                fp_part,
                e_part,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 0)
            .ofs(self.ofs)
            .rgb("fp_part", self.fp_part)
            .rgb("e_part", self.e_part)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for CausticResult {
    fn valid() -> BoxedStrategy<Self> {
        (any::<bool>(), pixel(), rgb16())
            .prop_map(|(tag, ofs, fp_part)| CausticResult { tag, ofs, fp_part })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 1)
            .ofs(self.ofs)
            .rgb("fp_part", self.fp_part)
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

impl Spec for IsRavgResult {
    fn valid() -> BoxedStrategy<Self> {
        (
            any::<bool>(),
            pixel(),
            fp16_nonneg(),
            prop::collection::vec(fp16_nonneg(), HW.c_j()),
        )
            .prop_map(|(tag, ofs, r_avg, p_li)| IsRavgResult {
                tag,
                ofs,
                r_avg,
                p_li,
            })
            .boxed()
    }
    fn expected(&self) -> Leaves {
        let mut l = Leaves::default()
            .u("tag", self.tag.into())
            .u("type", 2)
            .ofs(self.ofs)
            .f16("r_avg", self.r_avg);
        for (i, c) in self.p_li.iter().enumerate() {
            l = l.f16(&format!("p_li[{i}]"), *c);
        }
        l
    }
    fn ofs_mut(&mut self) -> &mut PixelOffset {
        &mut self.ofs
    }
}

pub(crate) fn gather_request() -> impl Strategy<Value = GatherRequest> {
    prop_oneof![
        CausticRequest::valid().prop_map(GatherRequest::Caustic),
        IsRavgRequest::valid().prop_map(GatherRequest::IsRavg),
    ]
}

pub(crate) fn gather_result() -> impl Strategy<Value = GatherResult> {
    prop_oneof![
        FgResult::valid().prop_map(GatherResult::FinalGather),
        CausticResult::valid().prop_map(GatherResult::Caustic),
        IsRavgResult::valid().prop_map(GatherResult::IsRavg),
    ]
}

/// Call `$f` (a generic fn of one type parameter `P: Spec`) for every packet type (full paths:
/// the types are resolved where the macro is used).
macro_rules! for_each_packet {
    ($f:ident) => {{
        $f::<pm_model::ray_caster::packets::EyeResult>();
        $f::<pm_model::ray_caster::packets::FgHit>();
        $f::<pm_model::controller::packets::CausticRequest>();
        $f::<pm_model::controller::packets::IsRavgRequest>();
        $f::<pm_model::controller::packets::FgRay>();
        $f::<pm_model::gatherer::packets::FgResult>();
        $f::<pm_model::gatherer::packets::CausticResult>();
        $f::<pm_model::gatherer::packets::IsRavgResult>();
    }};
}
pub(crate) use for_each_packet;

pub(crate) fn enc<P: Packet>(p: &P) -> PacketBits {
    encode(p, &HW).unwrap_or_else(|e| panic!("encoding {p:?}: {e}"))
}
