//! The benchmark family: a planar serial chain of N rigid links driven through N elastic
//! joints (Spong's reduced model), written as a `.lie` model.
//!
//! Link i turns by q_i relative to link i - 1, so its absolute angle is
//! p_i = q_1 + ... + q_i and its rate r_i = w_1 + ... + w_i. Its centre of mass sits lc_i
//! along it, link j < i contributes its length l_j, and with gravity g0 along -y the arm
//! lies horizontal at q = 0. From the links' Jacobians, in absolute angles,
//!
//!   Mabs_jk = S_jk cos(p_j - p_k) + [j = k] I_j,    S_jk = sum_{i >= max(j,k)} m_i a_ij a_ik
//!
//! with a_ij = l_j for j < i and lc_i for j = i; the Coriolis torques are
//! sum_k S_jk sin(p_j - p_k) r_k^2 and gravity g0 cos(p_j) (m_j lc_j + l_j sum_{i>j} m_i).
//! Relative coordinates map through T (p = T q, T lower triangular of ones):
//! M(q) = T' Mabs T and the torques sum from the tip, so the links obey
//! M(q) q'' = b = -T'(c + G) - K (q - th), and the rotors J th'' = K (q - th) + u.
//!
//! [`Form::Explicit`] writes M, b, det M and the cofactors of M as `let`s (the minors
//! by Laplace expansion, each shared) and the accelerations as adj(M) b / det M;
//! [`Form::Lagrangian`] writes the same arm as its Lagrangian. For N = 2 both are
//! `examples/two_link_flexible_arm.lie`'s arm.

use std::collections::BTreeMap;
use std::fmt::Write;

/// How the dynamics are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// `der(...)` equations over `let`s: M(q), b, the cofactors and det M.
    Explicit,
    /// A `lagrangian` block: kinetic energy, gravity and the springs.
    Lagrangian,
}

/// The parameter values of link i (0-based): the first two are the two-link example's.
struct Link {
    m: f64,
    l: f64,
    lc: f64,
    inertia: f64,
    rotor: f64,
    spring: f64,
}

const LINKS: [Link; 9] = [
    Link { m: 1.0, l: 0.5, lc: 0.25, inertia: 0.02, rotor: 0.005, spring: 40.0 },
    Link { m: 0.8, l: 0.4, lc: 0.2, inertia: 0.01, rotor: 0.004, spring: 30.0 },
    Link { m: 0.6, l: 0.35, lc: 0.175, inertia: 0.006, rotor: 0.003, spring: 25.0 },
    Link { m: 0.5, l: 0.3, lc: 0.15, inertia: 0.004, rotor: 0.003, spring: 20.0 },
    Link { m: 0.4, l: 0.25, lc: 0.125, inertia: 0.003, rotor: 0.002, spring: 15.0 },
    Link { m: 0.3, l: 0.2, lc: 0.1, inertia: 0.002, rotor: 0.002, spring: 12.0 },
    Link { m: 0.25, l: 0.18, lc: 0.09, inertia: 0.0015, rotor: 0.0015, spring: 10.0 },
    Link { m: 0.2, l: 0.15, lc: 0.075, inertia: 0.001, rotor: 0.0015, spring: 8.0 },
    Link { m: 0.15, l: 0.12, lc: 0.06, inertia: 0.0008, rotor: 0.001, spring: 6.0 },
];

/// The largest chain [`model`] writes.
pub const MAX_LINKS: usize = LINKS.len();

/// Gravity [m/s^2].
pub const G0: f64 = 9.81;

/// The closed-loop poles of link i's output (each error decays as (s + pole)^4).
fn pole(i: usize) -> u32 {
    15 + 5 * i as u32
}

/// The N-link chain as a `.lie` model called `name`, with three controllers on the link
/// angles: `fl` (each error decaying as (s + p_i)^4), `ifl` (the same with integral
/// action) and `sta` (super-twisting on (s + p_i)^3 surfaces, with the nominal
/// equivalent control).
///
/// # Panics
/// If `n` is 0 or more than [`MAX_LINKS`].
pub fn model(n: usize, form: Form, name: &str) -> String {
    assert!((1..=MAX_LINKS).contains(&n), "a chain has 1 to {MAX_LINKS} links");
    let mut out = String::new();
    let how = match form {
        Form::Explicit => "M(q) q'' = b solved as adj(M) b / det M",
        Form::Lagrangian => "from its Lagrangian",
    };
    let flags = if form == Form::Lagrangian { " --lagrangian" } else { "" };
    let _ = writeln!(out, "// A planar {n}-link arm with elastic joints (Spong's reduced model),");
    let _ = writeln!(out, "// {how}. Written by");
    let _ = writeln!(out, "//   cargo run -p liectl-tests --bin chain -- {n}{flags} --name {name}");
    let _ = writeln!(out, "// (the derivation is in tests/chain.rs). Links at angles q_i, each relative to the");
    let _ = writeln!(out, "// link before; rotors at th_i driving them through torsion springs k_i; gravity along");
    let _ = writeln!(out, "// -y, the arm horizontal at q = 0. The outputs are the link angles, each of relative");
    let _ = writeln!(out, "// degree 4: the model is full-state linearizable.");
    let _ = writeln!(out, "model {name} \"A planar {n}-link arm with elastic joints\"\n");
    parameters(&mut out, n);
    match form {
        Form::Explicit => explicit(&mut out, n),
        Form::Lagrangian => lagrangian(&mut out, n),
    }
    let _ = writeln!(out);
    for i in 1..=n {
        let _ = writeln!(out, "output y{i} = q{i}");
    }
    controllers(&mut out, n);
    out
}

/// `fl`, `ifl` and `sta`, one setting per output (a plain key for one output).
fn controllers(out: &mut String, n: usize) {
    let key = |k: &str, i: usize| if n == 1 { k.to_string() } else { format!("{k}.y{i}") };
    let per_output = |k: &str, text: &dyn Fn(u32) -> String| -> String {
        (1..=n).map(|i| format!("{} = {}", key(k, i), text(pole(i - 1)))).collect::<Vec<_>>().join("; ")
    };
    let _ = writeln!(out, "\n// Each link angle's error decays as (s + p)^4, p from 15 rad/s at the base.");
    let _ = writeln!(out, "controller fl : fl {{ {} }}", per_output("poly", &|p| format!("(s + {p})^4")));
    let _ = writeln!(out, "// The same with integral action, one integral of the error per output.");
    let _ = writeln!(
        out,
        "controller ifl : fl {{ {}; integral = true }}",
        per_output("poly", &|p| format!("(s + 10)*(s + {p})^4"))
    );
    let _ = writeln!(out, "// Super-twisting on one surface per output, with the nominal equivalent control.");
    let _ = writeln!(
        out,
        "controller sta : sta {{ {}; W = 2000; a = 100; equivalent = true }}",
        per_output("surface", &|p| format!("(s + {p})^3"))
    );
}

/// The gravity torque on joint i (0-based) with the arm horizontal (q = 0): the links
/// from i to the tip, sum_{j >= i} g0 (m_j lc_j + l_j sum_{k > j} m_k). The springs hold
/// it there with th_i = q_i + torque / k_i.
pub fn holding_torque(n: usize, i: usize) -> f64 {
    (i..n)
        .map(|j| {
            let beyond: f64 = LINKS[j + 1..n].iter().map(|l| l.m).sum();
            G0 * (LINKS[j].m * LINKS[j].lc + LINKS[j].l * beyond)
        })
        .sum()
}

/// The spring stiffness of joint i (0-based).
pub fn stiffness(i: usize) -> f64 {
    LINKS[i].spring
}

fn parameters(out: &mut String, n: usize) {
    for (i, link) in LINKS[..n].iter().enumerate() {
        let k = i + 1;
        let _ =
            writeln!(out, "param m{k} = {:?}\nparam lc{k} = {:?}\nparam I{k} = {:?}", link.m, link.lc, link.inertia);
        if k < n {
            let _ = writeln!(out, "param l{k} = {:?}", link.l);
        }
        let _ = writeln!(out, "param J{k} = {:?}\nparam k{k} = {:?}", link.rotor, link.spring);
    }
    let _ = writeln!(out, "const g0 = {G0:?}\n");
}

fn input_bound(n: usize, i: usize) -> u32 {
    // Room for twice the holding torque, at least 10 N m.
    let t = 2.0 * holding_torque(n, i);
    ((t / 10.0).ceil() as u32 * 10).max(10)
}

/// S_jk (0-based, j <= k), the coefficient of cos(p_j - p_k) in Mabs.
/// `m_{from}` + ... + `m_n` (1-based), parenthesized when a sum, or `None` if empty.
fn masses(from: usize, n: usize) -> Option<String> {
    let names: Vec<String> = (from..=n).map(|i| format!("m{i}")).collect();
    match names.len() {
        0 => None,
        1 => Some(names[0].clone()),
        _ => Some(format!("({})", names.join(" + "))),
    }
}

fn s_coefficient(n: usize, j: usize, k: usize) -> String {
    let (j1, k1) = (j + 1, k + 1);
    let beyond = masses(k + 2, n);
    if j == k {
        match beyond {
            Some(m) => format!("m{k1}*lc{k1}^2 + {m}*l{k1}^2"),
            None => format!("m{k1}*lc{k1}^2"),
        }
    } else {
        match beyond {
            Some(m) => format!("l{j1}*(m{k1}*lc{k1} + {m}*l{k1})"),
            None => format!("l{j1}*m{k1}*lc{k1}"),
        }
    }
}

/// The coefficient of link j's gravity torque, m_j lc_j + l_j sum_{i>j} m_i (0-based j).
fn gravity_coefficient(n: usize, j: usize) -> String {
    let j1 = j + 1;
    match masses(j + 2, n) {
        Some(m) => format!("(m{j1}*lc{j1} + {m}*l{j1})"),
        None => format!("m{j1}*lc{j1}"),
    }
}

fn states(out: &mut String, n: usize) {
    let links: Vec<String> = (1..=n).map(|i| format!("q{i} in [-pi, pi], w{i} in [-5, 5]")).collect();
    let rotors: Vec<String> = (1..=n).map(|i| format!("th{i} in [-pi, pi], v{i} in [-5, 5]")).collect();
    let inputs: Vec<String> = (1..=n).map(|i| format!("u{i} in [-{b}, {b}]", b = input_bound(n, i - 1))).collect();
    let _ = writeln!(out, "state {}", links.join(", "));
    let _ = writeln!(out, "state {}", rotors.join(", "));
    let _ = writeln!(out, "input {}\n", inputs.join(", "));
}

fn explicit(out: &mut String, n: usize) {
    states(out, n);
    let _ = writeln!(out, "// Absolute link angles and rates.");
    let _ = writeln!(out, "let p1 = q1");
    if n > 1 {
        let _ = writeln!(out, "let r1 = w1");
    }
    for i in 2..=n {
        let _ = writeln!(out, "let p{i} = p{} + q{i}\nlet r{i} = r{} + w{i}", i - 1, i - 1);
    }
    let _ = writeln!(out, "// Mabs = S_jk cos(p_j - p_k) + I_j on the diagonal, S_jk = sum m_i a_ij a_ik.");
    for j in 0..n {
        for k in j..n {
            let _ = writeln!(out, "let S{}{} = {}", j + 1, k + 1, s_coefficient(n, j, k));
        }
    }
    for j in 0..n {
        for k in j + 1..n {
            let (a, b) = (j + 1, k + 1);
            let _ = writeln!(out, "let c{a}{b} = cos(p{b} - p{a})\nlet s{a}{b} = sin(p{b} - p{a})");
        }
    }
    let mabs = |j: usize, k: usize| -> String {
        let (a, b) = (j.min(k) + 1, j.max(k) + 1);
        if j == k { format!("(S{a}{a} + I{a})") } else { format!("S{a}{b}*c{a}{b}") }
    };
    // M = T' Mabs T: M_ab = sum_{j >= a, k >= b} Mabs_jk, through the column sums
    // R_ak = sum_{j >= a} Mabs_jk.
    let _ = writeln!(out, "// M(q) = T' Mabs T, through the column sums R_ak = sum_{{j >= a}} Mabs_jk.");
    for a in (0..n).rev() {
        for k in 0..n {
            let below = if a + 1 < n { format!(" + R{}{}", a + 2, k + 1) } else { String::new() };
            let _ = writeln!(out, "let R{}{} = {}{below}", a + 1, k + 1, mabs(a, k));
        }
    }
    for a in 0..n {
        for b in (a..n).rev() {
            let right = if b + 1 < n { format!(" + M{}{}", a + 1, b + 2) } else { String::new() };
            let _ = writeln!(out, "let M{}{} = R{}{}{right}", a + 1, b + 1, a + 1, b + 1);
        }
    }
    let _ = writeln!(out, "// b = -T'(c + G) - K (q - th): Coriolis and gravity summed from the tip.");
    for j in (0..n).rev() {
        let j1 = j + 1;
        let mut terms = Vec::new();
        for k in 0..n {
            if k == j {
                continue;
            }
            let (a, b) = (j.min(k) + 1, j.max(k) + 1);
            // sin(p_j - p_k) = s_ab if j > k (b = j), -s_ab if j < k.
            let sign = if j > k { "" } else { "-" };
            terms.push(format!("{sign}S{a}{b}*s{a}{b}*r{}^2", k + 1));
        }
        terms.push(format!("g0*{}*cos(p{j1})", gravity_coefficient(n, j)));
        let tip = if j + 1 < n { format!(" + e{}", j + 2) } else { String::new() };
        let _ = writeln!(out, "let e{j1} = {}{tip}", terms.join(" + ").replace("+ -", "- "));
    }
    for a in 1..=n {
        let _ = writeln!(out, "let b{a} = -e{a} - k{a}*(q{a} - th{a})");
    }
    let minors = Minors::new(n);
    let _ = writeln!(out, "// The minors of M by Laplace expansion along their first row, each once.");
    out.push_str(&minors.text);
    let all: Vec<usize> = (0..n).collect();
    let det_terms: Vec<String> =
        (0..n).map(|c| signed(c, &format!("M{}*{}", entry(0, c), minors.name(&all[1..], &without(&all, c))))).collect();
    let _ = writeln!(out, "let detM = {}", join_signed(&det_terms));
    let _ = writeln!(out);
    for i in 0..n {
        // q''_i = sum_k C_ki b_k / det M, C_ki = (-1)^(k+i) det(M without row k, column i).
        let terms: Vec<String> = (0..n)
            .map(|k| signed(k + i, &format!("{}*b{}", minors.name(&without(&all, k), &without(&all, i)), k + 1)))
            .collect();
        let _ = writeln!(out, "der(q{}) = w{}", i + 1, i + 1);
        let _ = writeln!(out, "der(w{}) = ({})/detM", i + 1, join_signed(&terms));
    }
    for i in 1..=n {
        let _ = writeln!(out, "der(th{i}) = v{i}");
        let _ = writeln!(out, "der(v{i}) = (k{i}*(q{i} - th{i}) + u{i})/J{i}");
    }
}

/// `M_ab` by its upper-triangle name (M is symmetric), 1-based digits.
fn entry(a: usize, b: usize) -> String {
    format!("{}{}", a.min(b) + 1, a.max(b) + 1)
}

fn without(set: &[usize], x: usize) -> Vec<usize> {
    set.iter().copied().filter(|&v| v != x).collect()
}

fn signed(parity: usize, term: &str) -> String {
    if parity.is_multiple_of(2) { term.to_string() } else { format!("-{term}") }
}

fn join_signed(terms: &[String]) -> String {
    let mut s = String::new();
    for (i, t) in terms.iter().enumerate() {
        match (i, t.strip_prefix('-')) {
            (0, _) => s.push_str(t),
            (_, Some(rest)) => {
                let _ = write!(s, " - {rest}");
            }
            (_, None) => {
                let _ = write!(s, " + {t}");
            }
        }
    }
    s
}

/// The minors of M that the cofactors need, det(rows, cols), each a `let` once.
struct Minors {
    names: BTreeMap<(Vec<usize>, Vec<usize>), String>,
    text: String,
}

impl Minors {
    fn new(n: usize) -> Minors {
        let mut minors = Minors { names: BTreeMap::new(), text: String::new() };
        let all: Vec<usize> = (0..n).collect();
        for k in 0..n {
            for i in 0..n {
                minors.define(&without(&all, k), &without(&all, i));
            }
        }
        minors
    }

    /// The expression naming det(M[rows, cols]).
    fn name(&self, rows: &[usize], cols: &[usize]) -> String {
        match rows.len() {
            0 => "1".to_string(),
            1 => format!("M{}", entry(rows[0], cols[0])),
            _ => self.names[&(rows.to_vec(), cols.to_vec())].clone(),
        }
    }

    fn define(&mut self, rows: &[usize], cols: &[usize]) {
        if rows.len() < 2 || self.names.contains_key(&(rows.to_vec(), cols.to_vec())) {
            return;
        }
        for &c in cols {
            self.define(&rows[1..], &without(cols, c));
        }
        let terms: Vec<String> = cols
            .iter()
            .enumerate()
            .map(|(pos, &c)| {
                signed(pos, &format!("M{}*{}", entry(rows[0], c), self.name(&rows[1..], &without(cols, c))))
            })
            .collect();
        let digits = |s: &[usize]| s.iter().map(|v| (v + 1).to_string()).collect::<String>();
        let name = format!("D{}_{}", digits(rows), digits(cols));
        let _ = writeln!(self.text, "let {name} = {}", join_signed(&terms));
        self.names.insert((rows.to_vec(), cols.to_vec()), name);
    }
}

fn lagrangian(out: &mut String, n: usize) {
    let coords: Vec<String> =
        (1..=n).map(|i| format!("q{i} in [-pi, pi]")).chain((1..=n).map(|i| format!("th{i} in [-pi, pi]"))).collect();
    let inputs: Vec<String> = (1..=n).map(|i| format!("u{i} in [-{b}, {b}]", b = input_bound(n, i - 1))).collect();
    let _ = writeln!(out, "coords {}", coords.join(", "));
    let _ = writeln!(out, "input {}\n", inputs.join(", "));
    // Absolute angles and rates as text (a Lagrangian's rates are q_i').
    let angle = |j: usize| (1..=j).map(|i| format!("q{i}")).collect::<Vec<_>>().join(" + ");
    let rate = |j: usize| {
        let terms: Vec<String> = (1..=j).map(|i| format!("q{i}'")).collect();
        if j == 1 { terms[0].clone() } else { format!("({})", terms.join(" + ")) }
    };
    let mut energy = Vec::new();
    for i in 1..=n {
        // |v_i|^2 = sum_{j,k <= i} a_ij a_ik r_j r_k cos(p_j - p_k)
        let a = |j: usize| if j < i { format!("l{j}") } else { format!("lc{i}") };
        let mut square = Vec::new();
        for j in 1..=i {
            square.push(format!("{}^2*{}^2", a(j), rate(j)));
            for k in j + 1..=i {
                let between = (j + 1..=k).map(|x| format!("q{x}")).collect::<Vec<_>>().join(" + ");
                square.push(format!("2*{}*{}*{}*{}*cos({between})", a(j), a(k), rate(j), rate(k)));
            }
        }
        energy.push(format!("m{i}/2*({}) + I{i}/2*{}^2", square.join(" + "), rate(i)));
    }
    for i in 1..=n {
        energy.push(format!("J{i}/2*th{i}'^2"));
    }
    let mut potential = Vec::new();
    for i in 1..=n {
        // y_i = sum_{j < i} l_j sin(p_j) + lc_i sin(p_i)
        let mut height: Vec<String> = (1..i).map(|j| format!("l{j}*sin({})", angle(j))).collect();
        height.push(format!("lc{i}*sin({})", angle(i)));
        potential.push(format!("m{i}*g0*({})", height.join(" + ")));
    }
    for i in 1..=n {
        potential.push(format!("k{i}/2*(q{i} - th{i})^2"));
    }
    let _ = writeln!(out, "lagrangian {{");
    let _ = writeln!(out, "  L = {}", energy.join("\n    + "));
    let _ = writeln!(out, "    - {}", potential.join("\n    - "));
    for i in 1..=n {
        let _ = writeln!(out, "  force th{i} = u{i}");
    }
    let _ = writeln!(out, "}}");
}
