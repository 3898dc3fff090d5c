//! Text drawing in the style of PennyLane's `qml.draw`.
//!
//! ```text
//! 0: ──H──RY(1.00)──Rot(0.10,0.20,0.30)─╭●──Rot(0.70,0.80,0.90)─╭●─┤  <Z>
//! 1: ──H──RY(0.00)──Rot(0.40,0.50,0.60)─╰X──Rot(1.00,1.10,1.20)─╰X─┤
//! ```
//! Gates go into the leftmost column free on every wire they span; each
//! column is padded with `─` to its widest label.

use super::{Axis, Circuit, Gate, Op, Slot};
use crate::sim::kernels::EntanglerPerm;

enum Item {
    One(usize, String),
    Cnot(usize, usize),
}

fn fmt_angle(a: f64, decimals: Option<usize>) -> String {
    match decimals {
        Some(d) => format!("{a:.d$}"),
        None => String::new(),
    }
}

fn items(c: &Circuit, angles: &[f64], decimals: Option<usize>) -> Vec<Item> {
    let n = c.n_qubits();
    let mut out = Vec::new();
    let label = |name: &str, args: &[f64]| match decimals {
        None => name.to_string(),
        Some(_) => {
            let a: Vec<String> = args.iter().map(|&v| fmt_angle(v, decimals)).collect();
            format!("{name}({})", a.join(","))
        }
    };
    for op in &c.ops {
        match *op {
            Op::Block(b) => {
                let blk = &c.blocks[b];
                let q = blk.qubit;
                let mut k = 0;
                while k < blk.gates.len() {
                    match blk.gates[k] {
                        Gate::H => {
                            out.push(Item::One(q, "H".into()));
                            k += 1;
                        }
                        Gate::R(_, s) if matches!(c.slots[s], Slot::Param(_)) => {
                            // the three angles of one Rot
                            let a: Vec<f64> = blk.gates[k..k + 3]
                                .iter()
                                .map(|g| match *g {
                                    Gate::R(_, s) => angles[s],
                                    Gate::H => 0.0,
                                })
                                .collect();
                            out.push(Item::One(q, label("Rot", &a)));
                            k += 3;
                        }
                        Gate::R(axis, s) => {
                            let name = match axis {
                                Axis::X => "RX",
                                Axis::Y => "RY",
                                Axis::Z => "RZ",
                            };
                            out.push(Item::One(q, label(name, &[angles[s]])));
                            k += 1;
                        }
                    }
                }
            }
            Op::Entangle(p) => {
                for q in 0..n - 1 {
                    out.push(Item::Cnot(q, q + 1));
                }
                if p == EntanglerPerm::Ring {
                    out.push(Item::Cnot(n - 1, 0));
                }
            }
        }
    }
    out
}

/// The drawing of `c` with its angles.
pub(super) fn draw(c: &Circuit, angles: &[f64], decimals: Option<usize>) -> String {
    let n = c.n_qubits();
    // columns[col][wire] = the text of that cell (without padding)
    let mut columns: Vec<Vec<String>> = Vec::new();
    let mut next_free = vec![0usize; n];
    for item in items(c, angles, decimals) {
        let (lo, hi) = match item {
            Item::One(q, _) => (q, q),
            Item::Cnot(a, b) => (a.min(b), a.max(b)),
        };
        let col = next_free[lo..=hi].iter().copied().max().unwrap_or(0);
        if col == columns.len() {
            columns.push(vec!["─".to_string(); n]);
        }
        let cells = &mut columns[col];
        match item {
            Item::One(q, text) => cells[q] = format!("─{text}"),
            Item::Cnot(ctl, tgt) => {
                for (w, cell) in cells.iter_mut().enumerate().take(hi + 1).skip(lo) {
                    let sym = if w == ctl {
                        "●"
                    } else if w == tgt {
                        "X"
                    } else {
                        ""
                    };
                    let bracket = if w == lo {
                        "╭"
                    } else if w == hi {
                        "╰"
                    } else if sym.is_empty() {
                        "│"
                    } else {
                        "├"
                    };
                    *cell = format!("{bracket}{sym}");
                }
            }
        }
        for f in &mut next_free[lo..=hi] {
            *f = col + 1;
        }
    }
    // As PennyLane's tape_text: "w: " labels padded to one width; a column
    // is "─" + its cell padded with '─' to the widest, where a cell is "─"
    // + a gate label, or a bracket (╭ ├ │ ╰) + symbol for a CNOT; then "─┤"
    // and the measurement.
    let labels: Vec<String> = (0..n).map(|w| format!("{w}: ")).collect();
    let label_w = labels.iter().map(|l| l.len()).max().unwrap_or(0);
    let mut lines: Vec<String> = labels.iter().map(|l| format!("{l:<label_w$}")).collect();
    for col in &columns {
        let width = col.iter().map(|s| s.chars().count()).max().unwrap_or(0);
        for (line, cell) in lines.iter_mut().zip(col) {
            line.push('─');
            line.push_str(cell);
            line.extend(std::iter::repeat_n('─', width - cell.chars().count()));
        }
    }
    let readouts = &c.spec().readout_qubits;
    let mut text = String::new();
    for (w, line) in lines.iter().enumerate() {
        text.push_str(line);
        text.push_str("─┤");
        if readouts.contains(&w) {
            text.push_str("  <Z>");
        }
        text.push('\n');
    }
    text
}

#[cfg(test)]
mod tests {
    use crate::circuit::{Circuit, CircuitSpec, Encoding, Entangler};

    #[test]
    fn matches_pennylane_qml_draw() {
        // Printed by PennyLane 0.45.1 qml.draw for the same circuit
        // (H + RY encoding of x = (1, 0), L = 2, ring on 3 qubits), with
        // its trailing spaces after the unmeasured wire removed.
        let expected = "\
0: ──H────────────────────RY(1.00)──Rot(0.10,0.20,0.30)─╭●────╭X──Rot(1.00,1.10,1.20)─╭●────╭X─┤  <Z>
1: ──H────────────────────RY(0.00)──Rot(0.40,0.50,0.60)─╰X─╭●─│───Rot(1.30,1.40,1.50)─╰X─╭●─│──┤  <Z>
2: ──Rot(0.70,0.80,0.90)───────────────────────────────────╰X─╰●──Rot(1.60,1.70,1.80)────╰X─╰●─┤
";
        let spec = CircuitSpec {
            n_qubits: 3,
            layers: 2,
            encoding: Encoding::HadamardRy,
            entangler: Entangler::Ring,
            reupload: false,
            n_inputs: 2,
            readout_qubits: vec![0, 1],
        };
        let c = Circuit::new(&spec).unwrap();
        let p: Vec<f64> = (0..18).map(|j| 0.1 * (j + 1) as f64).collect();
        assert_eq!(c.draw(&[1.0, 0.0], &p, Some(2)).unwrap(), expected);
        let names = c.draw(&[1.0, 0.0], &p, None).unwrap();
        assert!(
            names.starts_with("0: ──H────RY──Rot─╭●────╭X──Rot"),
            "{names}"
        );
    }
}
