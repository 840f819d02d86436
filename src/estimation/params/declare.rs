//! The machinery of the parameter declarations: `declare_params!`, the [`Spec`] rows it
//! writes, the range checks and the unit-suffix forms of the keys.

use crate::estimation::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

/// A documented unit-suffix form of a key: `<key><suffix>` in `unit`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alt {
    /// Appended to the key, e.g. `_deg_h`.
    pub suffix: &'static str,
    /// The unit of that form, e.g. `deg/h`.
    pub unit: &'static str,
    /// SI value = value in this unit * factor.
    pub factor: f64,
}

/// Degrees per hour, for drift rates given in rad/s.
pub(crate) const DEG_H: Alt = Alt {
    suffix: "_deg_h",
    unit: "deg/h",
    factor: DEG_PER_HOUR,
};
/// Milli-g, for accelerations given in m/s^2.
pub(crate) const MG: Alt = Alt {
    suffix: "_mg",
    unit: "mg",
    factor: MILLI_G,
};
/// Milliradians, for angles given in rad.
pub(crate) const MRAD: Alt = Alt {
    suffix: "_mrad",
    unit: "mrad",
    factor: MILLIRAD,
};
/// Degrees, for angles given in rad.
pub(crate) const DEG: Alt = Alt {
    suffix: "_deg",
    unit: "deg",
    factor: std::f64::consts::PI / 180.0,
};
/// m/s per square-root hour, for a velocity random walk given in m/s/sqrt(s).
pub(crate) const M_S_SQRT_H: Alt = Alt {
    suffix: "_m_s_sqrt_h",
    unit: "m/s/sqrt(h)",
    factor: 1.0 / 60.0,
};
/// deg per square-root hour, for an angle random walk given in rad/sqrt(s).
pub(crate) const DEG_SQRT_H: Alt = Alt {
    suffix: "_deg_sqrt_h",
    unit: "deg/sqrt(h)",
    factor: std::f64::consts::PI / 180.0 / 60.0,
};

/// The range rule of one parameter on its own (rules between parameters are in each
/// group's `validate`).
#[derive(Debug, Clone, Copy)]
pub enum Check {
    /// Finite and > 0.
    Positive,
    /// Finite and >= 0.
    NonNegative,
    /// 0 < x < 1.
    OpenUnit,
    /// Finite and `min <= x <= max` (in SI).
    Range {
        /// Smallest allowed.
        min: f64,
        /// Largest allowed.
        max: f64,
    },
    /// `min <= n <= max`.
    Count {
        /// Smallest allowed.
        min: usize,
        /// Largest allowed.
        max: usize,
    },
    /// A string accepted by this function (e.g. a ROS topic name), which says why not.
    Name(fn(&str) -> Result<(), String>),
    /// Anything of the right type.
    Any,
}

/// A parameter whose value is one of a few names (a frame, a message type, a model).
pub trait Choice {
    /// The parameter-file spelling of the current value.
    fn as_str(&self) -> &'static str;
    /// Sets the value from its spelling; false when `text` names no choice.
    fn set_str(&mut self, text: &str) -> bool;
    /// Every spelling, for messages.
    fn choices(&self) -> Vec<&'static str>;
    /// Whether a parameters file writes the value in quotes (names with `/` do).
    fn quoted(&self) -> bool {
        false
    }
}

/// Read access to one field, by kind.
pub enum FieldRef<'a> {
    /// A real number.
    F64(&'a f64),
    /// A real number that may be left unset (no default: the user must say).
    OptF64(&'a Option<f64>),
    /// A count.
    Usize(&'a usize),
    /// A flag.
    Bool(&'a bool),
    /// Free text or a name.
    Str(&'a String),
    /// One of a few names.
    Choice(&'a dyn Choice),
}

/// Write access to one field, by kind.
pub enum FieldMut<'a> {
    /// A real number.
    F64(&'a mut f64),
    /// A real number that may be left unset.
    OptF64(&'a mut Option<f64>),
    /// A count.
    Usize(&'a mut usize),
    /// A flag.
    Bool(&'a mut bool),
    /// Free text or a name.
    Str(&'a mut String),
    /// One of a few names.
    Choice(&'a mut dyn Choice),
}

/// The field types a parameter may have.
pub trait ParamType {
    /// Read access.
    fn field_ref(&self) -> FieldRef<'_>;
    /// Write access.
    fn field_mut(&mut self) -> FieldMut<'_>;
}

macro_rules! plain_param_type {
    ($($ty:ty => $kind:ident),+) => {$(
        impl ParamType for $ty {
            fn field_ref(&self) -> FieldRef<'_> {
                FieldRef::$kind(self)
            }
            fn field_mut(&mut self) -> FieldMut<'_> {
                FieldMut::$kind(self)
            }
        }
    )+};
}
plain_param_type!(f64 => F64, Option<f64> => OptF64, usize => Usize, bool => Bool, String => Str);

/// Makes a [`Choice`] type usable as a parameter.
macro_rules! choice_param_type {
    ($($ty:ty),+) => {$(
        impl $crate::estimation::params::ParamType for $ty {
            fn field_ref(&self) -> $crate::estimation::params::FieldRef<'_> {
                $crate::estimation::params::FieldRef::Choice(self)
            }
            fn field_mut(&mut self) -> $crate::estimation::params::FieldMut<'_> {
                $crate::estimation::params::FieldMut::Choice(self)
            }
        }
    )+};
}
pub(crate) use choice_param_type;

/// A [`Choice`] parameter from one table of its variants and their spellings: `as_str`,
/// `parse` (ASCII case aside) and the `Choice` impl, so that a name is written once.
macro_rules! choice_names {
    ($ty:ident { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// The parameter-file spelling.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $($ty::$variant => $name,)+
                }
            }

            /// The variant spelled `text` (ASCII case aside: `ENU` is `enu`), if any.
            pub fn parse(text: &str) -> Option<Self> {
                [$($ty::$variant),+]
                    .into_iter()
                    .find(|v| v.as_str().eq_ignore_ascii_case(text))
            }
        }

        impl $crate::estimation::params::Choice for $ty {
            fn as_str(&self) -> &'static str {
                $ty::as_str(*self)
            }
            fn set_str(&mut self, text: &str) -> bool {
                $ty::parse(text).map(|v| *self = v).is_some()
            }
            fn choices(&self) -> Vec<&'static str> {
                vec![$($name),+]
            }
        }

        $crate::estimation::params::choice_param_type!($ty);
    };
}
pub(crate) use choice_names;

/// One parameter of a group `G`: what the file layer needs to read, check, document
/// and write it.
pub struct Spec<G: 'static> {
    /// The key in a parameters file (SI form), the field's name.
    pub key: &'static str,
    /// SI unit (`"-"` dimensionless, `"count"`, `"bool"`, `"topic"`, ...).
    pub unit: &'static str,
    /// One line: what the parameter is (the field doc's first line).
    pub doc: &'static str,
    /// Range rule.
    pub check: Check,
    /// Documented unit-suffix form.
    pub alt: Option<Alt>,
    /// `config/ins_health.yaml` writes the value in the [`Alt`] unit.
    pub file_in_alt: bool,
    /// Heading of the section this parameter opens in `config/ins_health.yaml`.
    pub section: Option<&'static str>,
    /// The field.
    pub get: for<'a> fn(&'a G) -> FieldRef<'a>,
    /// The field, mutably.
    pub set: for<'a> fn(&'a mut G) -> FieldMut<'a>,
}

impl<G> std::fmt::Debug for Spec<G> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spec").field("key", &self.key).finish()
    }
}

/// Declares a group of parameters: the struct (with each field's doc, unit and default
/// in its rustdoc), its `Default`, and `const SPECS: &[Spec<Self>]` in declaration
/// order. Each parameter:
///
/// ```text
/// [section "Heading";]
/// /// One-line meaning (the table's text).
/// /// More lines for rustdoc only.
/// name: Type = default_expr; unit "m/s", check Check [, alt ALT [in_file]];
/// ```
macro_rules! declare_params {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(section $section:literal;)?
                #[doc = $summary:literal]
                $(#[doc = $more:literal])*
                $field:ident : $ty:ty = $default:expr;
                unit $unit:literal, check $check:expr
                $(, alt $alt:expr $(=> $in_file:ident)?)?;
            )+
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $(
                #[doc = $summary]
                #[doc = ""]
                #[doc = concat!("Unit: `", $unit, "`; default `", stringify!($default), "`.")]
                $(#[doc = $more])*
                pub $field: $ty,
            )+
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($field: $default,)+ }
            }
        }

        impl $name {
            /// Every parameter of the group, in file order.
            pub(crate) const SPECS: &'static [$crate::estimation::params::Spec<$name>] = &[$(
                $crate::estimation::params::Spec {
                    key: stringify!($field),
                    unit: $unit,
                    doc: $summary,
                    check: $check,
                    alt: declare_params!(@alt $($alt)?),
                    file_in_alt: declare_params!(@in_file $($($in_file)?)?),
                    section: declare_params!(@section $($section)?),
                    get: |p| $crate::estimation::params::ParamType::field_ref(&p.$field),
                    set: |p| $crate::estimation::params::ParamType::field_mut(&mut p.$field),
                },
            )+];
        }
    };
    (@alt) => { None };
    (@alt $alt:expr) => { Some($alt) };
    (@in_file) => { false };
    (@in_file $x:ident) => { true };
    (@section) => { None };
    (@section $s:literal) => { Some($s) };
}
pub(crate) use declare_params;

/// A parameter value that its own rule (or a rule between parameters) refuses.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("parameter '{key}': {reason}")]
pub struct InvalidParam {
    /// The key (SI form).
    pub key: String,
    /// What is wrong, with the value.
    pub reason: String,
}

/// Checks one value against its rule; `unit` is the unit the value is expressed in
/// (quoted in the message).
///
/// # Errors
/// Why the value is refused, e.g. `must be a finite number > 0 s, got -5`.
pub fn check_value(check: Check, value: &FieldRef<'_>, unit: &str) -> Result<(), String> {
    let unit_sp = if unit == "-" {
        String::new()
    } else {
        format!(" {unit}")
    };
    match (check, value) {
        (Check::Positive, FieldRef::F64(x)) if !(x.is_finite() && **x > 0.0) => {
            Err(format!("must be a finite number > 0{unit_sp}, got {x}"))
        }
        (Check::NonNegative, FieldRef::F64(x)) if !(x.is_finite() && **x >= 0.0) => {
            Err(format!("must be a finite number >= 0{unit_sp}, got {x}"))
        }
        (Check::OpenUnit, FieldRef::F64(x)) if !(**x > 0.0 && **x < 1.0) => {
            Err(format!("must be > 0 and < 1, got {x}"))
        }
        (Check::Range { min, max }, FieldRef::OptF64(Some(x)))
            if !(x.is_finite() && *x >= min && *x <= max) =>
        {
            Err(format!(
                "must be a finite number in [{min}, {max}]{unit_sp}, got {x}"
            ))
        }
        (Check::Range { min, max }, FieldRef::F64(x))
            if !(x.is_finite() && **x >= min && **x <= max) =>
        {
            Err(format!(
                "must be a finite number in [{min}, {max}]{unit_sp}, got {x}"
            ))
        }
        (Check::Count { min, max }, FieldRef::Usize(n)) if **n < min || **n > max => {
            Err(format!("must be an integer in {min}..={max}, got {n}"))
        }
        (Check::Name(valid), FieldRef::Str(s)) => valid(s),
        _ => Ok(()),
    }
}

/// Checks every field of a group on its own rule.
///
/// # Errors
/// [`InvalidParam`] naming the first offending key.
pub fn validate_fields<G>(group: &G, specs: &[Spec<G>]) -> Result<(), InvalidParam> {
    for s in specs {
        check_value(s.check, &(s.get)(group), s.unit).map_err(|reason| InvalidParam {
            key: s.key.to_owned(),
            reason,
        })?;
    }
    Ok(())
}

/// Checks `lo < hi` (`strict`) or `lo <= hi`, naming `lo` in the error.
///
/// # Errors
/// [`InvalidParam`] on `lo`'s key when the order does not hold.
pub fn ordered(
    lo: (&str, f64),
    hi: (&str, f64),
    strict: bool,
    show: impl Fn(f64) -> String,
) -> Result<(), InvalidParam> {
    let ((lo, lo_v), (hi, hi_v)) = (lo, hi);
    if (strict && lo_v < hi_v) || (!strict && lo_v <= hi_v) {
        return Ok(());
    }
    let op = if strict { "<" } else { "<=" };
    Err(InvalidParam {
        key: lo.to_owned(),
        reason: format!("must be {op} {hi} ({}), got {}", show(hi_v), show(lo_v)),
    })
}
