//! "Did you mean": the closest of the names a command knows to a name it does not.

/// `" (did you mean 'x'?)"` for the candidate closest to `word`, if it is close; else `""`.
pub fn suggest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    let w = word.to_lowercase();
    let best = candidates
        .into_iter()
        .map(|c| (levenshtein(&w, &c.to_lowercase()), c))
        .min_by_key(|&(d, _)| d);
    match best {
        Some((d, c)) if d > 0 && d <= (word.chars().count() / 3).max(2) => {
            format!(" (did you mean '{c}'?)")
        }
        Some((0, c)) if c != word => format!(" (did you mean '{c}'?)"),
        _ => String::new(),
    }
}

/// Edit distance: insertions, deletions, substitutions and swaps of two neighbouring characters
/// (the optimal string alignment distance), so that a typo like `dop835` is one edit from
/// `dop853`, nearer than `dopri5`.
fn levenshtein(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    // Rows i − 2, i − 1 and i of the distance table.
    let mut before: Vec<usize> = vec![0; b.len() + 1];
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut row: Vec<usize> = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        row[0] = i;
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut d = (prev[j - 1] + cost).min(prev[j] + 1).min(row[j - 1] + 1);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d = d.min(before[j - 2] + 1);
            }
            row[j] = d;
        }
        std::mem::swap(&mut before, &mut prev);
        std::mem::swap(&mut prev, &mut row);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn did_you_mean() {
        assert_eq!(levenshtein("pendulm", "pendulum"), 1);
        assert_eq!(suggest("pendulm", ["knife_edge", "pendulum"]), " (did you mean 'pendulum'?)");
        assert_eq!(suggest("xyz", ["knife_edge", "pendulum"]), "");
        assert_eq!(suggest("s2", ["S1", "S2"]), " (did you mean 'S2'?)");
        assert_eq!(levenshtein("dop835", "dop853"), 1);
        assert_eq!(levenshtein("", "abc"), 3);
        assert_eq!(levenshtein("kitten", "sitting"), 3);
        assert_eq!(
            suggest("dop835", ["rk4", "dopri5", "dop853", "radau5"]),
            " (did you mean 'dop853'?)"
        );
    }
}
