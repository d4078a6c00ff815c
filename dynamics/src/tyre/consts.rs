//! The Magic Formula's coefficients: the published set ([`MfCoefficients`]) and the folded
//! constants the formula reads ([`TyreConsts`], Vehicle7's terms, from its parameters or a
//! published set; [`MfExtras`], the full PAC2002 set's further terms).

use crate::params::Params;
use crate::scalar::Scalar;

/// A struct of named fields of one type `T`, with `map` over every field (the list of names
/// is written once, here in the struct).
macro_rules! named_fields {
    ($(#[$m:meta])* pub struct $name:ident<T> { $($(#[$fm:meta])* $f:ident,)* }) => {
        $(#[$m])*
        pub struct $name<T> {
            $($(#[$fm])* pub $f: T,)*
        }

        impl<T: Copy> $name<T> {
            /// `f` applied to every field (e.g. to make every lane of a SIMD type the value).
            #[inline(always)]
            pub fn map<U>(&self, f: impl Fn(T) -> U) -> $name<U> {
                $name { $($f: f(self.$f),)* }
            }

            /// True when `f` holds for every field.
            pub fn all(&self, f: impl Fn(T) -> bool) -> bool {
                true $(&& f(self.$f))*
            }
        }
    };
}

named_fields! {
    /// The Magic Formula coefficients of Vehicle7's form with the scaling factors and road
    /// friction folded in, computed once per step from the parameters ([`TyreConsts::new`])
    /// or from a published set ([`TyreConsts::from_coefficients`]). The lateral peak friction
    /// is carried negative (ISO signs: PDY1 < 0 in Vehicle7's table).
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct TyreConsts<T> {
        /// Nominal load Fz0 \[N\].
        fz0,
        /// 1 / Fz0 [1/N].
        inv_fz0,
        /// Longitudinal shape factor Cx (PCX1).
        cx,
        /// Longitudinal peak friction at Fz0, PDX1 lambda_mux mu.
        mux_a,
        /// Its load dependence, PDX2 lambda_mux mu.
        mux_b,
        /// Longitudinal curvature PEX1.
        ex1,
        /// PEX2 (linear in dfz).
        ex2,
        /// PEX3 (quadratic in dfz).
        ex3,
        /// Slip stiffness per load, PKX1 lambda_kx.
        kx1,
        /// PKX2 lambda_kx.
        kx2,
        /// Its exponential load dependence PKX3.
        kx3,
        /// Lateral shape factor Cy (PCY1).
        cy,
        /// Lateral peak friction at Fz0 (negative), PDY1 lambda_muy mu.
        muy_a,
        /// Its load dependence, PDY2 lambda_muy mu.
        muy_b,
        /// Lateral curvature PEY1.
        ey1,
        /// PEY2.
        ey2,
        /// 2 PKY1 lambda_ky / PKY2: the cornering stiffness per load at zero load.
        ky_a,
        /// 1 / (PKY2 Fz0) [1/N].
        inv_ky_fz,
        /// Combined slip, longitudinal weight: RBX1.
        rbx1,
        /// RBX2.
        rbx2,
        /// RCX1.
        rcx1,
        /// Combined slip, lateral weight: RBY1.
        rby1,
        /// RBY2.
        rby2,
        /// RCY1.
        rcy1,
        /// Trail stiffness factor QBZ1 lambda_ky / mu_y.
        bt1,
        /// QBZ2 lambda_ky / mu_y.
        bt2,
        /// QBZ3 lambda_ky / mu_y.
        bt3,
        /// Trail shape factor QCZ1.
        ct,
        /// Trail peak QDZ1 R0 / Fz0 [m/N].
        dt1,
        /// QDZ2 R0 / Fz0 [m/N].
        dt2,
        /// Trail curvature QEZ1.
        et1,
        /// QEZ2.
        et2,
        /// Lever arm of Fx in Mz per lateral force, SSZ2 R0 / Fz0 [m/N].
        sz,
        /// The number 1 (the formula is generic over number types without constants).
        one,
    }
}

impl<T: Scalar> TyreConsts<T> {
    /// Fold the parameters (coefficients, scaling factors lambda, road friction `mu`) into the
    /// constants the formula uses.
    pub fn new(p: &Params<T>) -> Self {
        let fz0 = p.tyre_fz0();
        let inv_fz0 = fz0.recip();
        let mu_x = p.lambda_mux() * p.mu();
        let mu_y = p.lambda_muy() * p.mu();
        let bt_scale = p.lambda_ky() * mu_y.recip();
        let r0_fz0 = p.tyre_r0() * inv_fz0;
        TyreConsts {
            fz0,
            inv_fz0,
            cx: p.pcx1(),
            mux_a: p.pdx1() * mu_x,
            mux_b: p.pdx2() * mu_x,
            ex1: p.pex1(),
            ex2: p.pex2(),
            ex3: p.pex3(),
            kx1: p.pkx1() * p.lambda_kx(),
            kx2: p.pkx2() * p.lambda_kx(),
            kx3: p.pkx3(),
            cy: p.pcy1(),
            muy_a: p.pdy1() * mu_y,
            muy_b: p.pdy2() * mu_y,
            ey1: p.pey1(),
            ey2: p.pey2(),
            ky_a: p.pky1() * 2.0 * p.lambda_ky() * p.pky2().recip(),
            inv_ky_fz: (p.pky2() * fz0).recip(),
            rbx1: p.rbx1(),
            rbx2: p.rbx2(),
            rcx1: p.rcx1(),
            rby1: p.rby1(),
            rby2: p.rby2(),
            rcy1: p.rcy1(),
            bt1: p.qbz1() * bt_scale,
            bt2: p.qbz2() * bt_scale,
            bt3: p.qbz3() * bt_scale,
            ct: p.qcz1(),
            dt1: p.qdz1() * r0_fz0,
            dt2: p.qdz2() * r0_fz0,
            et1: p.qez1(),
            et2: p.qez2(),
            sz: p.ssz2() * r0_fz0,
            one: T::c(1.0),
        }
    }

    /// True when no constant carries a derivative part.
    pub fn is_constant(&self) -> bool {
        self.all(|v| v.is_constant())
    }

    /// The real parts.
    pub fn re(&self) -> TyreConsts<f64> {
        self.map(|v| v.re())
    }
}

impl TyreConsts<f64> {
    /// The same constants as another scalar type (no derivative parts).
    pub fn cast<U: Scalar>(&self) -> TyreConsts<U> {
        self.map(U::c)
    }

    /// Fold a full coefficient set: friction scaled by `mu` (peak frictions, vertical shifts,
    /// residual torque), trail slopes divided by it (as in [`TyreConsts::new`]), mu_y stored
    /// negative as this module carries it (the published PDY1, PDY2 negated: D and B of the
    /// lateral curve change sign together, so the curve is the same), R0 / Fz0 factors of the
    /// aligning moment multiplied in.
    pub fn from_coefficients(c: &MfCoefficients) -> (Self, MfExtras<f64>) {
        let mu = c.mu;
        let r0_fz0 = c.r0 / c.fz0;
        let k = TyreConsts {
            fz0: c.fz0,
            inv_fz0: 1.0 / c.fz0,
            cx: c.pcx1,
            mux_a: c.pdx1 * mu,
            mux_b: c.pdx2 * mu,
            ex1: c.pex1,
            ex2: c.pex2,
            ex3: c.pex3,
            kx1: c.pkx1,
            kx2: c.pkx2,
            kx3: c.pkx3,
            cy: c.pcy1,
            muy_a: -c.pdy1 * mu,
            muy_b: -c.pdy2 * mu,
            ey1: c.pey1,
            ey2: c.pey2,
            ky_a: c.pky1 * 2.0 / c.pky2,
            inv_ky_fz: 1.0 / (c.pky2 * c.fz0),
            rbx1: c.rbx1,
            rbx2: c.rbx2,
            rcx1: c.rcx1,
            rby1: c.rby1,
            rby2: c.rby2,
            rcy1: c.rcy1,
            bt1: c.qbz1 / mu,
            bt2: c.qbz2 / mu,
            bt3: c.qbz3 / mu,
            ct: c.qcz1,
            dt1: c.qdz1 * r0_fz0,
            dt2: c.qdz2 * r0_fz0,
            et1: c.qez1,
            et2: c.qez2,
            sz: c.ssz2 * r0_fz0,
            one: 1.0,
        };
        let x = MfExtras {
            pdx3: c.pdx3,
            pex4: c.pex4,
            phx1: c.phx1,
            phx2: c.phx2,
            svx1: c.pvx1 * mu,
            svx2: c.pvx2 * mu,
            rex1: c.rex1,
            rex2: c.rex2,
            rhx1: c.rhx1,
            pdy3: c.pdy3,
            pey3: c.pey3,
            pey4: c.pey4,
            pky3: c.pky3,
            phy1: c.phy1,
            phy2: c.phy2,
            phy3: c.phy3,
            svy1: c.pvy1 * mu,
            svy2: c.pvy2 * mu,
            svy3: c.pvy3 * mu,
            svy4: c.pvy4 * mu,
            rby3: c.rby3,
            rey1: c.rey1,
            rey2: c.rey2,
            rhy1: c.rhy1,
            rhy2: c.rhy2,
            rvy1: c.rvy1,
            rvy2: c.rvy2,
            rvy3: c.rvy3,
            rvy4: c.rvy4,
            rvy5: c.rvy5,
            rvy6: c.rvy6,
            qbz4: c.qbz4,
            qbz5: c.qbz5,
            br9: c.qbz9 / mu,
            qbz10: c.qbz10,
            qdz3: c.qdz3,
            qdz4: c.qdz4,
            dr6: c.qdz6 * c.r0 * mu,
            dr7: c.qdz7 * c.r0 * mu,
            dr8: c.qdz8 * c.r0 * mu,
            dr9: c.qdz9 * c.r0 * mu,
            et3: c.qez3,
            qez4: c.qez4,
            qez5: c.qez5,
            qhz1: c.qhz1,
            qhz2: c.qhz2,
            qhz3: c.qhz3,
            qhz4: c.qhz4,
            s1: c.ssz1 * c.r0,
            s3: c.ssz3 * c.r0,
            s4: c.ssz4 * c.r0,
        };
        (k, x)
    }
}

/// A full Magic Formula coefficient set with PAC2002 names and published signs (PDY1 > 0,
/// PKY1 < 0), scaling factors 1, plus the road friction scale. Camber coefficients multiply
/// gamma in rad.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)] // the fields are the published coefficient names
pub struct MfCoefficients {
    /// Nominal load Fz0 \[N\] (FNOMIN).
    pub fz0: f64,
    /// Unloaded radius R0 \[m\].
    pub r0: f64,
    /// Road friction scale (multiplies both peak frictions).
    pub mu: f64,
    pub pcx1: f64,
    pub pdx1: f64,
    pub pdx2: f64,
    pub pdx3: f64,
    pub pex1: f64,
    pub pex2: f64,
    pub pex3: f64,
    pub pex4: f64,
    pub pkx1: f64,
    pub pkx2: f64,
    pub pkx3: f64,
    pub phx1: f64,
    pub phx2: f64,
    pub pvx1: f64,
    pub pvx2: f64,
    pub rbx1: f64,
    pub rbx2: f64,
    pub rcx1: f64,
    pub rex1: f64,
    pub rex2: f64,
    pub rhx1: f64,
    pub pcy1: f64,
    pub pdy1: f64,
    pub pdy2: f64,
    pub pdy3: f64,
    pub pey1: f64,
    pub pey2: f64,
    pub pey3: f64,
    pub pey4: f64,
    pub pky1: f64,
    pub pky2: f64,
    pub pky3: f64,
    pub phy1: f64,
    pub phy2: f64,
    pub phy3: f64,
    pub pvy1: f64,
    pub pvy2: f64,
    pub pvy3: f64,
    pub pvy4: f64,
    pub rby1: f64,
    pub rby2: f64,
    pub rby3: f64,
    pub rcy1: f64,
    pub rey1: f64,
    pub rey2: f64,
    pub rhy1: f64,
    pub rhy2: f64,
    pub rvy1: f64,
    pub rvy2: f64,
    pub rvy3: f64,
    pub rvy4: f64,
    pub rvy5: f64,
    pub rvy6: f64,
    pub qbz1: f64,
    pub qbz2: f64,
    pub qbz3: f64,
    pub qbz4: f64,
    pub qbz5: f64,
    pub qbz9: f64,
    pub qbz10: f64,
    pub qcz1: f64,
    pub qdz1: f64,
    pub qdz2: f64,
    pub qdz3: f64,
    pub qdz4: f64,
    pub qdz6: f64,
    pub qdz7: f64,
    pub qdz8: f64,
    pub qdz9: f64,
    pub qez1: f64,
    pub qez2: f64,
    pub qez3: f64,
    pub qez4: f64,
    pub qez5: f64,
    pub qhz1: f64,
    pub qhz2: f64,
    pub qhz3: f64,
    pub qhz4: f64,
    pub ssz1: f64,
    pub ssz2: f64,
    pub ssz3: f64,
    pub ssz4: f64,
}

named_fields! {
    /// The coefficients of the full set that Vehicle7's [`TyreConsts`] has no place for, with
    /// the road friction and the R0 factors folded in (see [`TyreConsts::from_coefficients`]).
    #[derive(Clone, Copy, Debug, PartialEq)]
    #[allow(missing_docs)] // folded coefficients named after their source
    pub struct MfExtras<T> {
        pdx3, pex4, phx1, phx2, svx1, svx2, rex1, rex2, rhx1, pdy3, pey3, pey4, pky3, phy1,
        phy2, phy3, svy1, svy2, svy3, svy4, rby3, rey1, rey2, rhy1, rhy2, rvy1, rvy2, rvy3,
        rvy4, rvy5, rvy6, qbz4, qbz5, br9, qbz10, qdz3, qdz4, dr6, dr7, dr8, dr9, et3, qez4,
        qez5, qhz1, qhz2, qhz3, qhz4, s1, s3, s4,
    }
}
