//! Delta debugging (Zeller's ddmin, complements only) of a failing input: over its lines,
//! then its tokens, then its characters, each pass keeping whatever still fails the same
//! way, then the same passes again until none removes anything.
//!
//! **Invariant:** every candidate tried is valid UTF-8 (units are whole lines, tokens of
//! [`super::mutate::tokens`], or characters), and the result fails whenever the input did.

use super::mutate::tokens;
use std::time::Instant;

/// The smallest text found, within `deadline`, for which `fails` still holds.
/// `fails(text)` must hold for `text` itself.
pub fn minimize(text: &str, deadline: Instant, fails: &mut dyn FnMut(&str) -> bool) -> String {
    let mut best = text.to_string();
    loop {
        let before = best.len();
        for split in [lines as fn(&str) -> Vec<String>, token_units, chars] {
            if Instant::now() >= deadline {
                return best;
            }
            let units = split(&best);
            best = ddmin(units, deadline, fails).concat();
        }
        if best.len() == before {
            return best;
        }
    }
}

fn lines(text: &str) -> Vec<String> {
    text.split_inclusive('\n').map(str::to_string).collect()
}

fn token_units(text: &str) -> Vec<String> {
    tokens(text.as_bytes()).iter().map(|t| text[t.start..t.end].to_string()).collect()
}

fn chars(text: &str) -> Vec<String> {
    text.chars().map(String::from).collect()
}

/// ddmin over `units`: removes chunks of n (starting at halves), keeps a removal that
/// still fails, and halves the chunks when none does, down to single units.
fn ddmin(mut units: Vec<String>, deadline: Instant, fails: &mut dyn FnMut(&str) -> bool) -> Vec<String> {
    let mut n = 2usize;
    while units.len() >= 2 && Instant::now() < deadline {
        let chunk = units.len().div_ceil(n);
        let mut removed = false;
        let mut start = 0;
        while start < units.len() {
            if Instant::now() >= deadline {
                return units;
            }
            let end = (start + chunk).min(units.len());
            let candidate: String = units[..start].concat() + &units[end..].concat();
            if fails(&candidate) {
                units.drain(start..end);
                removed = true;
                // The next chunk now starts where this one did.
            } else {
                start = end;
            }
        }
        if removed {
            n = n.saturating_sub(1).max(2);
        } else if chunk == 1 {
            break;
        } else {
            n = (n * 2).min(units.len());
        }
    }
    if units.len() == 1 && fails("") {
        units.clear();
    }
    units
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn finds_the_one_line_that_matters() {
        let text = "model m\nstate x\ninput u\nder(x) = u/0\noutput y = x\n";
        let deadline = Instant::now() + Duration::from_secs(10);
        let small = minimize(text, deadline, &mut |t| t.contains("/0"));
        assert_eq!(small, "/0");
    }

    #[test]
    fn keeps_what_is_needed_together() {
        let text = "a\nb\nc\nd\ne\nf\n";
        let deadline = Instant::now() + Duration::from_secs(10);
        let small = minimize(text, deadline, &mut |t| t.contains('b') && t.contains('e'));
        assert_eq!(small, "be");
    }
}
