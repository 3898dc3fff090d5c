//! Text drawing in the style of PennyLane's `qml.draw`.
//!
//! ```text
//! 0: ──H──RY(1.00)──Rot(0.10,0.20,0.30)─╭●──Rot(0.70,0.80,0.90)─╭●─┤  <Z>
//! 1: ──H──RY(0.00)──Rot(0.40,0.50,0.60)─╰X──Rot(1.00,1.10,1.20)─╰X─┤
//! ```
//! Gates go into the leftmost column free on every wire they span; each
//! column is padded with `─` to its widest label. Long circuits wrap into
//! blocks of at most [`Circuit::DRAW_MAX_LENGTH`] (100) columns, as
//! `qml.draw`'s `max_length` does.

use super::{Axis, Circuit, Encoding, Entangler, Gate, Op, Slot};
use crate::kernels::EntanglerPerm;

enum Item {
    One(usize, String),
    Cnot(usize, usize),
}

fn fmt_angle(a: f64, decimals: Option<usize>) -> String {
    match decimals {
        // Rust's formatter takes at most u16::MAX decimals (and panics on
        // more); an f64 has 17 significant digits.
        Some(d) => {
            let d = d.min(17);
            format!("{a:.d$}")
        }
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

/// The drawing of `c` with its angles, wrapped at
/// [`Circuit::DRAW_MAX_LENGTH`] columns.
pub(super) fn draw(c: &Circuit, angles: &[f64], decimals: Option<usize>) -> String {
    draw_at(c, angles, decimals, Circuit::DRAW_MAX_LENGTH)
}

/// The drawing wrapped at `max_length` columns (`qml.draw(max_length=...)`).
fn draw_at(c: &Circuit, angles: &[f64], decimals: Option<usize>, max_length: usize) -> String {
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
    render(n, &columns, &c.spec().readout_qubits, max_length)
}

/// The text of the drawing, laid out and wrapped as PennyLane's
/// `tape_text` (the text of `qml.draw`) does.
///
/// Lines start with the wire label `"w: "`, right-justified to the widest.
/// Each layer (column) adds its filler (`─`) and its cells padded with the
/// filler to the widest; `─┤` closes the operations; the readouts form one
/// last layer with filler `' '` and cells `" <Z>"`. A layer that would take
/// a line past `max_length - 4` characters (past `max_length` for the last
/// layer) first ends the block: its lines get `" ···"`, an empty line
/// follows, and the next block's lines start `"w: ··· "`. Trailing spaces
/// are dropped (PennyLane pads the wires it does not read out).
fn render(n: usize, columns: &[Vec<String>], readouts: &[usize], max_length: usize) -> String {
    const SUFFIX: &str = " ···";
    let labels = |prefix: &str| -> Vec<String> {
        let l: Vec<String> = (0..n).map(|w| format!("{w}: {prefix}")).collect();
        let width = l.iter().map(|s| s.chars().count()).max().unwrap_or(0);
        l.iter().map(|s| format!("{s:>width$}")).collect()
    };
    let readout_cells: Vec<String> = (0..n)
        .map(|w| if readouts.contains(&w) { " <Z>" } else { " " }.to_string())
        .collect();
    let mut layers: Vec<(&[String], char)> = columns.iter().map(|c| (&c[..], '─')).collect();
    if !readouts.is_empty() {
        layers.push((&readout_cells, ' '));
    }
    let mut text = String::new();
    let mut totals = labels("");
    for (i, (cells, filler)) in layers.iter().enumerate() {
        let width = cells.iter().map(|s| s.chars().count()).max().unwrap_or(0);
        let cur_max = if i + 1 < layers.len() {
            max_length.saturating_sub(SUFFIX.chars().count())
        } else {
            max_length
        };
        let used = totals.first().map_or(0, |t| t.chars().count());
        if used + width + 1 > cur_max {
            for line in &totals {
                text.push_str(line);
                text.push_str(SUFFIX);
                text.push('\n');
            }
            text.push('\n');
            totals = labels("··· ");
        }
        for (line, cell) in totals.iter_mut().zip(cells.iter()) {
            line.push(*filler);
            line.push_str(cell);
            line.extend(std::iter::repeat_n(*filler, width - cell.chars().count()));
        }
        if i + 1 == columns.len() {
            for line in &mut totals {
                line.push_str("─┤");
            }
        }
    }
    for line in &totals {
        text.push_str(line.trim_end_matches(' '));
        text.push('\n');
    }
    text
}

impl Circuit {
    /// The width at which [`Circuit::draw`] wraps a drawing into blocks:
    /// PennyLane's default `max_length` of `qml.draw`.
    pub const DRAW_MAX_LENGTH: usize = 100;

    /// The lines that go above a saved drawing (`circuit.txt`): what it
    /// shows. `seed` is the run's seed; `trained` says whether the Rot
    /// angles are the parameters after training (else the initial ones).
    pub fn caption(&self, seed: u64, trained: bool) -> String {
        let s = self.spec();
        let readouts: Vec<String> = s.readout_qubits.iter().map(|w| w.to_string()).collect();
        let params = if trained {
            "the parameters after training"
        } else {
            "the initial parameters (the run did not train)"
        };
        format!(
            "# The policy circuit of seed {seed} in qml.draw's layout (wrapped at {max} columns):\n\
             # {n} qubits, {l} layers, {enc} encoding{re}, {ent} entangler, <Z> read out on qubit(s) {ro}.\n\
             # Encoding angles: the normalised initial state x0; Rot angles: {params}.\n\n",
            max = Self::DRAW_MAX_LENGTH,
            n = s.n_qubits,
            l = s.layers,
            enc = match s.encoding {
                Encoding::Rxyz => "rxyz",
                Encoding::HadamardRy => "hadamard-ry",
                Encoding::Ry => "ry",
            },
            re = if s.reupload { " (re-uploaded)" } else { "" },
            ent = match s.entangler {
                Entangler::Ring => "ring",
                Entangler::Chain => "chain",
                Entangler::None => "no",
            },
            ro = readouts.join(", "),
        )
    }
}

#[cfg(test)]
mod tests {
    use crate::circuit::{Circuit, CircuitSpec, Encoding, Entangler};

    /// The rxyz + ring circuit of `tests/data/qml_draw/draw.py`, parameters
    /// 0.1 (j + 1), drawn with 2 decimals wrapped at `max_length`.
    fn drawn(n: usize, layers: usize, x: &[f64], readouts: &[usize], max_length: usize) -> String {
        let spec = CircuitSpec {
            n_qubits: n,
            layers,
            encoding: Encoding::Rxyz,
            entangler: Entangler::Ring,
            reupload: false,
            n_inputs: x.len(),
            readout_qubits: readouts.to_vec(),
        };
        let c = Circuit::new(&spec).unwrap();
        let p: Vec<f64> = (0..3 * n * layers).map(|j| 0.1 * (j + 1) as f64).collect();
        let mut angles = vec![0.0; c.slots.len()];
        c.fill_angles(&mut angles, x, &p).unwrap();
        super::draw_at(&c, &angles, Some(2), max_length)
    }

    /// A drawing printed by PennyLane 0.45.1 (`tests/data/qml_draw/draw.py`),
    /// without the trailing spaces it pads unread wires with.
    fn pennylane(text: &str) -> String {
        text.lines()
            .map(|l| l.trim_end_matches(' ').to_string() + "\n")
            .collect()
    }

    #[test]
    fn wraps_long_circuits_as_qml_draw_does() {
        let room = [-0.8, -0.4, 0.2];
        let cases = [
            (
                drawn(6, 4, &room, &[0, 1, 2], 100),
                include_str!("../../../../tests/data/qml_draw/room_100.txt"),
            ),
            (
                drawn(6, 4, &room, &[0, 1, 2], 40),
                include_str!("../../../../tests/data/qml_draw/room_40.txt"),
            ),
            (
                drawn(10, 1, &[0.3, -0.2], &[0, 1], 100),
                include_str!("../../../../tests/data/qml_draw/tracking_100.txt"),
            ),
            (
                drawn(10, 1, &[0.3, -0.2], &[0, 1], 40),
                include_str!("../../../../tests/data/qml_draw/tracking_40.txt"),
            ),
            (
                drawn(11, 1, &[0.1], &[0], 100),
                include_str!("../../../../tests/data/qml_draw/n11_100.txt"),
            ),
            (
                drawn(11, 1, &[0.1], &[0], 40),
                include_str!("../../../../tests/data/qml_draw/n11_40.txt"),
            ),
        ];
        for (i, (ours, theirs)) in cases.iter().enumerate() {
            assert_eq!(*ours, pennylane(theirs), "case {i}:\n{ours}");
        }
    }

    #[test]
    fn the_default_drawing_fits_in_100_columns() {
        let spec = CircuitSpec {
            n_qubits: 6,
            layers: 4,
            encoding: Encoding::Rxyz,
            entangler: Entangler::Ring,
            reupload: false,
            n_inputs: 3,
            readout_qubits: vec![0, 1, 2],
        };
        let c = Circuit::new(&spec).unwrap();
        let p = vec![-1.234; 72];
        let text = c.draw(&[-0.8, -0.4, 0.2], &p, Some(2)).unwrap();
        assert_eq!(text.matches("\n\n").count(), 2, "three blocks:\n{text}");
        for line in text.lines() {
            assert!(
                line.chars().count() <= 100,
                "{} columns: {line}",
                line.chars().count()
            );
        }
        let caption = c.caption(3, true);
        assert!(
            caption.starts_with("# The policy circuit of seed 3"),
            "{caption}"
        );
        for part in [
            "6 qubits, 4 layers, rxyz encoding, ring entangler",
            "qubit(s) 0, 1, 2",
            "after training",
            "100 columns",
        ] {
            assert!(caption.contains(part), "{part}: {caption}");
        }
        assert!(c.caption(0, false).contains("initial parameters"));
        assert!(caption.ends_with("\n\n"));
    }

    #[test]
    fn matches_pennylane_qml_draw() {
        // Printed by PennyLane 0.45.1 qml.draw for the same circuit
        // (H + RY encoding of x = (1, 0), L = 2, ring on 3 qubits): 100
        // columns, so the readouts wrap into a second block. The trailing
        // spaces PennyLane pads the unread wire 2 with are removed.
        let expected = "\
0: ──H────────────────────RY(1.00)──Rot(0.10,0.20,0.30)─╭●────╭X──Rot(1.00,1.10,1.20)─╭●────╭X─┤ ···
1: ──H────────────────────RY(0.00)──Rot(0.40,0.50,0.60)─╰X─╭●─│───Rot(1.30,1.40,1.50)─╰X─╭●─│──┤ ···
2: ──Rot(0.70,0.80,0.90)───────────────────────────────────╰X─╰●──Rot(1.60,1.70,1.80)────╰X─╰●─┤ ···

0: ···   <Z>
1: ···   <Z>
2: ···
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
