//! FMI 3.0 in the host: the library with its `fmi3*` entry points
//! (`library`), a safe Co-Simulation instance ([`Instance3`]) with the
//! method shapes of the FMI 2.0 [`Instance`](super::Instance), and the
//! value-reference handles of array elements.
//!
//! Arrays: a name in [`Fmu::real_refs`](super::Fmu::real_refs) and friends
//! is a scalar (`x`), a whole array (`y`, read as its elements `y[1]`,
//! `y[2]`, ... in row-major order) or one element (`y[2]`, `m[1,2]`;
//! 1-based). One `fmi3GetFloat64` call reads all the arrays named, and the
//! handles pick the elements asked for.

pub(crate) mod instance;
pub(crate) mod library;
mod view;

pub use view::MeInstance3;

pub use instance::{
    DiscreteStates3, FmuState3, Instance3, Instance3Options, Step3, fmi3_type_name,
};

use std::marker::PhantomData;

use crate::desc::{ModelDescription, VarType, Variable};

use super::{Error, Refs};

/// How the values of FMI 3.0 handles are laid out: the variables called
/// (each once), the number of values the call moves and, for each handle,
/// its position in that buffer.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Elements {
    /// The value references passed to `fmi3Get*`/`fmi3Set*`.
    pub call_vrs: Vec<u32>,
    /// The number of values of all of them.
    pub n_values: usize,
    /// For handle i, its index in the buffer of `n_values`.
    pub pick: Vec<usize>,
    /// Whether `pick` is `0..n_values` (a set call needs no read first).
    pub whole: bool,
}

/// Splits `y[2]` / `m[1,2]` into the name and 1-based indices.
fn split_element(name: &str) -> Option<(&str, Vec<usize>)> {
    let open = name.rfind('[')?;
    let inner = name[open + 1..].strip_suffix(']')?;
    let idx: Option<Vec<usize>> = inner.split(',').map(|t| t.trim().parse().ok()).collect();
    Some((&name[..open], idx?))
}

/// The element names of an array variable, row-major (`y[1]`, ... or
/// `m[1,1]`, `m[1,2]`, ...).
pub fn element_names(v: &Variable) -> Vec<String> {
    if v.dimensions.is_empty() {
        return vec![v.name.clone()];
    }
    let mut names = Vec::with_capacity(v.size());
    let mut idx = vec![1usize; v.dimensions.len()];
    for _ in 0..v.size() {
        let text: Vec<String> = idx.iter().map(usize::to_string).collect();
        names.push(format!("{}[{}]", v.name, text.join(",")));
        for d in (0..idx.len()).rev() {
            if idx[d] < v.dimensions[d] {
                idx[d] += 1;
                break;
            }
            idx[d] = 1;
        }
    }
    names
}

/// Resolves FMI 3.0 names (scalars, arrays, elements) of the given types.
pub(crate) fn refs<T, S: AsRef<str>>(
    md: &ModelDescription,
    fmu_id: u64,
    names: &[S],
    types: &[VarType],
    requested: &'static str,
) -> Result<Refs<T>, Error> {
    // (variable index, element offset or None for all of it)
    let mut wanted: Vec<(usize, Option<usize>)> = Vec::with_capacity(names.len());
    for name in names {
        let name = name.as_ref();
        let index = |n: &str| md.variables.iter().position(|v| v.name == n);
        let (vi, offset) = match index(name) {
            Some(vi) => (vi, None),
            None => {
                let Some((base, idx)) = split_element(name) else {
                    return Err(Error::UnknownVariable(name.to_string()));
                };
                let vi = index(base).ok_or_else(|| Error::UnknownVariable(name.to_string()))?;
                let v = &md.variables[vi];
                if v.dimensions.len() != idx.len()
                    || idx
                        .iter()
                        .zip(&v.dimensions)
                        .any(|(&i, &d)| i == 0 || i > d)
                {
                    return Err(Error::BadValue {
                        name: name.to_string(),
                        message: format!(
                            "no such element: \"{base}\" has dimensions {:?} (indices start at 1)",
                            v.dimensions
                        ),
                    });
                }
                let offset = idx
                    .iter()
                    .zip(&v.dimensions)
                    .fold(0, |acc, (&i, &d)| acc * d + (i - 1));
                (vi, Some(offset))
            }
        };
        let v = &md.variables[vi];
        if !types.contains(&v.ty) {
            return Err(Error::TypeMismatch {
                name: name.to_string(),
                actual: v.ty.name(),
                requested,
            });
        }
        wanted.push((vi, offset));
    }
    // Each variable called once, in first-named order.
    let mut call: Vec<usize> = vec![];
    for &(vi, _) in &wanted {
        if !call.contains(&vi) {
            call.push(vi);
        }
    }
    let mut base = Vec::with_capacity(call.len());
    let mut n_values = 0usize;
    for &vi in &call {
        base.push(n_values);
        n_values += md.variables[vi].size();
    }
    let mut pick = vec![];
    let mut out_names = vec![];
    let mut vrs = vec![];
    for &(vi, offset) in &wanted {
        let v = &md.variables[vi];
        let b = base[call.iter().position(|&c| c == vi).unwrap_or(0)];
        match offset {
            Some(o) => {
                pick.push(b + o);
                out_names.push(element_names(v).swap_remove(o));
                vrs.push(v.value_reference);
            }
            None => {
                for (k, n) in element_names(v).into_iter().enumerate() {
                    pick.push(b + k);
                    out_names.push(n);
                    vrs.push(v.value_reference);
                }
            }
        }
    }
    let whole = pick.len() == n_values && pick.iter().enumerate().all(|(i, &p)| i == p);
    Ok(Refs {
        vrs,
        names: out_names,
        fmu: fmu_id,
        _t: PhantomData,
        elements: Some(Elements {
            call_vrs: call
                .iter()
                .map(|&vi| md.variables[vi].value_reference)
                .collect(),
            n_values,
            pick,
            whole,
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn element_names_are_row_major_and_one_based() {
        assert_eq!(split_element("m[1, 2]"), Some(("m", vec![1, 2])));
        assert_eq!(split_element("m"), None);
        assert_eq!(split_element("m[x]"), None);
    }
}
