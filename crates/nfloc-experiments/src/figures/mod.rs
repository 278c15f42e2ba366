//! The figures, one module each (docs/figures.md, "How to add a figure"). Each module holds the
//! figure's typed scheme ids, its plan, what one unit computes, its table and picture where they
//! are not the line figure's, and the paper's claims its data decide.

/// Declares a figure's typed scheme ids: an enum whose variants carry the scheme's name (the
/// `scheme` column of the tables), with `ALL` in table order.
macro_rules! scheme_ids {
    ($(#[$m:meta])* $vis:vis enum $name:ident { $($(#[$vm:meta])* $v:ident = $label:literal,)* }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        $vis enum $name {
            $($(#[$vm])* $v,)*
        }

        impl $name {
            /// Every scheme, in table order.
            pub const ALL: &'static [$name] = &[$($name::$v),*];
        }

        impl $crate::experiment::SchemeId for $name {
            fn label(self) -> &'static str {
                match self {
                    $($name::$v => $label,)*
                }
            }
        }
    };
}

pub mod bounds_ladder;
pub mod convergence;
pub mod crb_vs_snr;
pub mod heatmap;
pub mod near_far;
pub mod planar;
pub mod quantisation;
pub mod rmse_vs_m;
pub mod rmse_vs_nt;
pub mod rmse_vs_snr;
pub mod track;
