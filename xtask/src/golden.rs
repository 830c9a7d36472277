//! Golden-file comparison: numbers within a stated tolerance, all other text exactly, with a readable diff.
//!
//! Tolerance: a number may differ from the blessed one by one unit in its last printed decimal place
//! (a value on a rounding boundary may print either way) plus 1e-6 of its magnitude (floating-point
//! differences between platforms' maths libraries). Integers, hashes and words must match exactly.

/// Compares `actual` to the blessed `expected` text; `Err` carries a diff of the lines that differ.
pub(crate) fn compare(expected: &str, actual: &str) -> Result<(), String> {
    let (exp, act): (Vec<&str>, Vec<&str>) = (expected.lines().collect(), actual.lines().collect());
    let mut diff = String::new();
    for n in 0..exp.len().max(act.len()) {
        let (e, a) = (exp.get(n).copied(), act.get(n).copied());
        let same = match (e, a) {
            (Some(e), Some(a)) => lines_match(e, a),
            _ => false,
        };
        if !same {
            diff.push_str(&format!(
                "line {}:\n  - {}\n  + {}\n",
                n + 1,
                e.unwrap_or("<none>"),
                a.unwrap_or("<none>")
            ));
        }
    }
    if diff.is_empty() { Ok(()) } else { Err(diff) }
}

fn lines_match(expected: &str, actual: &str) -> bool {
    let (e, a): (Vec<&str>, Vec<&str>) =
        (expected.split_whitespace().collect(), actual.split_whitespace().collect());
    e.len() == a.len() && e.iter().zip(&a).all(|(e, a)| tokens_match(e, a))
}

fn tokens_match(expected: &str, actual: &str) -> bool {
    if expected == actual {
        return true;
    }
    let (e, a) = (trim_brackets(expected), trim_brackets(actual));
    // Only decimals get a tolerance: an integer token is a count, which must be exact.
    let Some(decimals) = e.split_once('.').map(|(_, frac)| frac.len()) else {
        return false;
    };
    match (e.parse::<f64>(), a.parse::<f64>()) {
        (Ok(x), Ok(y)) => {
            let last_digit = 10f64.powi(-(decimals as i32));
            (x - y).abs() <= last_digit * 1.000_001 + 1e-6 * x.abs().max(y.abs())
        }
        _ => false,
    }
}

/// A number as printed inside a list or tuple, without its punctuation.
fn trim_brackets(token: &str) -> &str {
    token.trim_end_matches([',', ';', ')', ']']).trim_start_matches(['(', '['])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn numbers_within_a_printed_unit_match() {
        assert!(compare("area = 12.345\n", "area = 12.346\n").is_ok());
        assert!(compare("bbox = [1.50, 2.00]\n", "bbox = [1.51, 2.00]\n").is_ok());
    }

    #[test]
    fn larger_drift_counts_and_words_are_reported() {
        let err = compare("area = 12.345\nvoxels = 10\n", "area = 12.400\nvoxels = 11\n").unwrap_err();
        assert!(err.contains("line 1") && err.contains("line 2"), "{err}");
        assert!(compare("hash = 00ff\n", "hash = 00fe\n").is_err());
        assert!(compare("a = 1\n", "a = 1\nb = 2\n").unwrap_err().contains("<none>"));
    }
}
