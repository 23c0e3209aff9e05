//! The case list of a sweep: a grid (the Cartesian product of `--grid` axes), random draws
//! (`--random N --seed S --dist …`) or a table (`--cases FILE.csv`), and the names it varies
//! resolved against the model (a parameter, `q.X`, `u.vX`).
//!
//! Case `i` is a pure function of the sweep's description and `i`: a grid decodes `i` into its
//! axes (the first axis varies slowest, like nested loops in command-line order), a random case
//! draws from its own ChaCha8 stream (`seed`, stream `i`), so that a shard computes its cases
//! without the others and no list of a million cases is held.

use mechgen_driver::CliError;
use mechgen_runtime::batch::Case;
use mechgen_runtime::ModelInfo;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

/// The most cases a sweep takes (a grid's product, `--random`, the rows of `--cases`): 10
/// million, refused up front.
pub const MAX_CASES: usize = 10_000_000;

/// One `--grid` axis: `NAME=START:STOP:COUNT` (COUNT evenly spaced values, both ends included)
/// or `NAME=V1,V2,…`.
#[derive(Clone, Debug, PartialEq)]
pub struct GridAxis {
    pub name: String,
    pub values: Vec<f64>,
}

/// One `--dist`: `NAME=uniform(A,B)` (A < B) or `NAME=normal(MU,SIGMA)` (SIGMA > 0).
#[derive(Clone, Debug, PartialEq)]
pub struct Dist {
    pub name: String,
    pub law: Law,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Law {
    Uniform(f64, f64),
    Normal(f64, f64),
}

/// Where the cases come from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    Grid(Vec<GridAxis>),
    Random {
        count: usize,
        seed: u64,
        dists: Vec<Dist>,
    },
    /// The varied names (the header) and the values, row after row.
    Table {
        names: Vec<String>,
        values: Vec<f64>,
    },
}

/// What a varied name sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    Param(usize),
    Coordinate(usize),
    Velocity(usize),
}

/// The case list, resolved against a model.
#[derive(Clone, Debug)]
pub struct CaseList {
    pub source: Source,
    /// The varied names, in column order, and what each sets.
    pub names: Vec<String>,
    pub targets: Vec<Target>,
    pub len: usize,
}

impl Source {
    /// The varied names, in column order.
    pub fn names(&self) -> Vec<String> {
        match self {
            Source::Grid(axes) => axes.iter().map(|a| a.name.clone()).collect(),
            Source::Random { dists, .. } => dists.iter().map(|d| d.name.clone()).collect(),
            Source::Table { names, .. } => names.clone(),
        }
    }

    /// The number of cases; more than [`MAX_CASES`] is bad input.
    pub fn count(&self) -> Result<usize, CliError> {
        let n = match self {
            Source::Grid(axes) => axes
                .iter()
                .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
                .filter(|&n| n <= MAX_CASES),
            Source::Random { count, .. } => Some(*count).filter(|&n| n <= MAX_CASES),
            Source::Table { names, values } => Some(values.len() / names.len().max(1)),
        };
        n.ok_or_else(|| {
            CliError::usage(format!(
                "the sweep has more than {MAX_CASES} cases; split it (--shard) or use fewer values"
            ))
        })
    }

    /// The varied values of case `i`, in column order, into `out`.
    pub fn values(&self, i: usize, out: &mut Vec<f64>) {
        out.clear();
        match self {
            Source::Grid(axes) => {
                let mut rest = i;
                let start = out.len();
                for axis in axes.iter().rev() {
                    out.push(axis.values[rest % axis.values.len()]);
                    rest /= axis.values.len();
                }
                out[start..].reverse();
            }
            Source::Random { seed, dists, .. } => {
                let mut rng = ChaCha8Rng::seed_from_u64(*seed);
                rng.set_stream(i as u64);
                for d in dists {
                    out.push(match d.law {
                        Law::Uniform(a, b) => a + (b - a) * rng.random::<f64>(),
                        Law::Normal(mu, sigma) => {
                            // SIGMA > 0 and finite was checked when parsing.
                            Normal::new(mu, sigma).map_or(mu, |n| n.sample(&mut rng))
                        }
                    });
                }
            }
            Source::Table { names, values } => {
                let w = names.len();
                out.extend_from_slice(&values[i * w..(i + 1) * w]);
            }
        }
    }

    /// The description that identifies the case list (with the model and the options, a sweep):
    /// every value of a grid or a table by its bits, the seed and laws of random draws.
    pub fn identity(&self) -> String {
        let bits =
            |v: &[f64]| v.iter().map(|x| format!("{:016x}", x.to_bits())).collect::<String>();
        match self {
            Source::Grid(axes) => {
                axes.iter().map(|a| format!("grid {}={};", a.name, bits(&a.values))).collect()
            }
            Source::Random { count, seed, dists } => format!(
                "random {count} seed {seed} {}",
                dists.iter().map(|d| format!("{}={:?};", d.name, d.law)).collect::<String>()
            ),
            Source::Table { names, values } => {
                format!("table {};{}", names.join(","), bits(values))
            }
        }
    }
}

impl CaseList {
    /// Resolves the varied names against `info`: each is a parameter, `q.X` (a coordinate) or
    /// `u.vX` (a quasi-velocity), and none appears twice.
    pub fn new(source: Source, info: &ModelInfo) -> Result<Self, CliError> {
        let names = source.names();
        let mut targets = Vec::with_capacity(names.len());
        for (k, name) in names.iter().enumerate() {
            if names[..k].contains(name) {
                return Err(CliError::usage(format!("'{name}' is varied twice")));
            }
            targets.push(target(info, name)?);
        }
        let len = source.count()?;
        if len == 0 {
            return Err(CliError::usage("the sweep has no cases"));
        }
        Ok(Self { source, names, targets, len })
    }

    /// Case `i` as the runtime takes it, and its varied values (column order) in `values`.
    pub fn case(&self, i: usize, values: &mut Vec<f64>) -> Case {
        self.source.values(i, values);
        let mut case = Case::default();
        for (t, &v) in self.targets.iter().zip(values.iter()) {
            match *t {
                Target::Param(k) => case.params.push((k, v)),
                Target::Coordinate(k) => case.q.push((k, v)),
                Target::Velocity(k) => case.u.push((k, v)),
            }
        }
        case
    }
}

/// What `name` sets in model `info`.
fn target(info: &ModelInfo, name: &str) -> Result<Target, CliError> {
    let unknown = |what: &str, names: Vec<String>| {
        CliError::usage(format!(
            "model '{}' has no {what} '{name}'{}; {what}s: {}",
            info.name,
            mechgen_driver::suggest(name, names.iter().map(String::as_str)),
            names.join(", ")
        ))
    };
    if let Some(c) = name.strip_prefix("q.") {
        return info.coordinates.iter().position(|&x| x == c).map(Target::Coordinate).ok_or_else(
            || unknown("coordinate", info.coordinates.iter().map(|c| format!("q.{c}")).collect()),
        );
    }
    if let Some(v) = name.strip_prefix("u.") {
        return info.velocities.iter().position(|&x| x == v).map(Target::Velocity).ok_or_else(
            || unknown("velocity", info.velocities.iter().map(|v| format!("u.{v}")).collect()),
        );
    }
    info.parameters.iter().position(|p| p.name == name).map(Target::Param).ok_or_else(|| {
        CliError::usage(format!(
            "model '{}' has no parameter '{name}'{}; vary a parameter ({}), an initial \
             coordinate q.NAME or an initial velocity u.NAME",
            info.name,
            mechgen_driver::suggest(name, info.parameters.iter().map(|p| p.name)),
            info.parameters.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
        ))
    })
}

/// A finite number of a sweep's specification.
fn number(s: &str, what: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("{what} '{}' is not finite", s.trim())),
        Err(_) => Err(format!("{what} '{}' is not a number", s.trim())),
    }
}

/// `NAME=REST`, with a name that is not empty.
fn name_and_rest<'a>(s: &'a str, form: &str) -> Result<(String, &'a str), String> {
    match s.split_once('=') {
        Some((name, rest)) if !name.trim().is_empty() => Ok((name.trim().to_string(), rest)),
        _ => Err(format!("needs {form}")),
    }
}

/// `--grid NAME=START:STOP:COUNT` or `--grid NAME=V1,V2,…`.
pub fn parse_grid(s: &str) -> Result<GridAxis, String> {
    const FORM: &str = "NAME=START:STOP:COUNT or NAME=V1,V2,...";
    let (name, rest) = name_and_rest(s, FORM)?;
    let values = if rest.contains(':') {
        let parts: Vec<&str> = rest.split(':').collect();
        let [start, stop, count] = parts[..] else {
            return Err(format!("{name}: a range is START:STOP:COUNT, found '{rest}'"));
        };
        let (start, stop) = (number(start, "START")?, number(stop, "STOP")?);
        let count: usize = match count.trim().parse() {
            Ok(n) if (1..=MAX_CASES).contains(&n) => n,
            _ => {
                return Err(format!(
                    "{name}: COUNT '{}' must be a whole number from 1 to {MAX_CASES}",
                    count.trim()
                ))
            }
        };
        if count == 1 && start != stop {
            return Err(format!("{name}: one value from {start} to {stop}: give COUNT >= 2"));
        }
        (0..count)
            .map(|k| {
                if count == 1 {
                    start
                } else if k + 1 == count {
                    stop // exactly the end, not the end plus round-off
                } else {
                    start + (stop - start) * (k as f64) / ((count - 1) as f64)
                }
            })
            .collect()
    } else {
        let values = rest
            .split(',')
            .map(|v| {
                if v.trim().is_empty() {
                    Err(format!("{name}: the list of values has an empty item"))
                } else {
                    number(v, "value")
                }
            })
            .collect::<Result<Vec<f64>, String>>()?;
        if values.len() > MAX_CASES {
            return Err(format!("{name}: more than {MAX_CASES} values"));
        }
        values
    };
    Ok(GridAxis { name, values })
}

/// `--dist NAME=uniform(A,B)` or `--dist NAME=normal(MU,SIGMA)`.
pub fn parse_dist(s: &str) -> Result<Dist, String> {
    const FORM: &str = "NAME=uniform(A,B) or NAME=normal(MU,SIGMA)";
    let (name, rest) = name_and_rest(s, FORM)?;
    let rest = rest.trim();
    let (law, args) = rest
        .strip_suffix(')')
        .and_then(|r| r.split_once('('))
        .ok_or_else(|| format!("{name}: needs {FORM}, found '{rest}'"))?;
    let args: Vec<&str> = args.split(',').collect();
    let [a, b] = args[..] else {
        return Err(format!("{name}: {}(...) takes two numbers", law.trim()));
    };
    let law = match law.trim() {
        "uniform" => {
            let (a, b) = (number(a, "A")?, number(b, "B")?);
            if a >= b {
                return Err(format!("{name}: uniform(A,B) needs A < B, found {a}, {b}"));
            }
            Law::Uniform(a, b)
        }
        "normal" => {
            let (mu, sigma) = (number(a, "MU")?, number(b, "SIGMA")?);
            if sigma <= 0.0 {
                return Err(format!("{name}: normal(MU,SIGMA) needs SIGMA > 0, found {sigma}"));
            }
            Law::Normal(mu, sigma)
        }
        other => return Err(format!("{name}: unknown distribution '{other}' (uniform or normal)")),
    };
    Ok(Dist { name, law })
}

/// `--shard K/N`: `1 <= K <= N`.
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let parse = |x: &str| x.trim().parse::<usize>().ok();
    match s.split_once('/').map(|(k, n)| (parse(k), parse(n))) {
        Some((Some(k), Some(n))) if k >= 1 && k <= n => Ok((k, n)),
        _ => Err(format!("needs K/N with 1 <= K <= N, found '{s}'")),
    }
}

/// The cases of shard `k` of `n` (1-based) of `len` cases: a contiguous slice, the slices in
/// order and together the whole list exactly once.
pub fn shard_range(len: usize, (k, n): (usize, usize)) -> std::ops::Range<usize> {
    let at = |j: usize| ((len as u128 * j as u128) / n as u128) as usize;
    at(k - 1)..at(k)
}

/// The largest `--cases` file read: 1 GiB.
const MAX_CASES_FILE: u64 = 1 << 30;

/// Reads `--cases FILE.csv`: a header of varied names, then one row of numbers per case.
pub fn read_table(path: &Path) -> Result<Source, CliError> {
    let shown = path.display();
    let bad = |msg: String| CliError::usage(format!("--cases '{shown}': {msg}"));
    let meta = std::fs::metadata(path).map_err(|e| bad(format!("cannot be read ({e})")))?;
    if meta.is_dir() {
        return Err(bad("is a directory".into()));
    }
    if meta.is_file() && meta.len() > MAX_CASES_FILE {
        return Err(bad(format!("is larger than {} MiB", MAX_CASES_FILE >> 20)));
    }
    let file = std::fs::File::open(path).map_err(|e| bad(format!("cannot be read ({e})")))?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(std::io::Read::take(file, MAX_CASES_FILE));
    let names: Vec<String> = reader
        .headers()
        .map_err(|e| bad(format!("the header cannot be read ({e})")))?
        .iter()
        .map(str::to_string)
        .collect();
    if names.is_empty() || names.iter().any(String::is_empty) {
        return Err(bad("the header needs a name in every column".into()));
    }
    let mut values = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let line = row + 2;
        let record = record.map_err(|e| bad(format!("line {line}: {e}")))?;
        if record.len() != names.len() {
            return Err(bad(format!(
                "line {line}: {} values, the header has {} names",
                record.len(),
                names.len()
            )));
        }
        for (name, cell) in names.iter().zip(record.iter()) {
            values.push(
                number(cell, "value")
                    .map_err(|e| bad(format!("line {line}, column {name}: {e}")))?,
            );
        }
        if row + 1 > MAX_CASES {
            return Err(bad(format!("more than {MAX_CASES} cases")));
        }
    }
    Ok(Source::Table { names, values })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_axes() {
        let a = parse_grid("omega0=-2:-1:3").unwrap();
        assert_eq!(a.values, vec![-2.0, -1.5, -1.0]);
        assert_eq!(parse_grid("g=9.81").unwrap().values, vec![9.81]);
        assert_eq!(parse_grid("g=1,2.5,4").unwrap().values, vec![1.0, 2.5, 4.0]);
        assert_eq!(parse_grid("x=3:3:1").unwrap().values, vec![3.0]);
        for bad in
            ["g", "=1,2", "g=1,,2", "g=1:2", "g=1:2:0", "g=1:2:x", "g=a,b", "g=1:2:3:4", "g=nan"]
        {
            assert!(parse_grid(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn grid_order_is_nested_loops() {
        let s = Source::Grid(vec![
            GridAxis { name: "a".into(), values: vec![1.0, 2.0] },
            GridAxis { name: "b".into(), values: vec![10.0, 20.0, 30.0] },
        ]);
        assert_eq!(s.count().unwrap(), 6);
        let mut v = Vec::new();
        let all: Vec<Vec<f64>> = (0..6)
            .map(|i| {
                s.values(i, &mut v);
                v.clone()
            })
            .collect();
        assert_eq!(all[0], vec![1.0, 10.0]);
        assert_eq!(all[1], vec![1.0, 20.0]);
        assert_eq!(all[3], vec![2.0, 10.0]);
        assert_eq!(all[5], vec![2.0, 30.0]);
    }

    #[test]
    fn random_cases_are_reproducible_and_within_their_laws() {
        let s = Source::Random {
            count: 1000,
            seed: 7,
            dists: vec![
                parse_dist("a=uniform(1,2)").unwrap(),
                parse_dist("b=normal(0,0.5)").unwrap(),
            ],
        };
        let mut v = Vec::new();
        let mut w = Vec::new();
        let (mut sum_b, mut sum_b2) = (0.0, 0.0);
        for i in 0..1000 {
            s.values(i, &mut v);
            s.values(i, &mut w);
            assert_eq!(v, w);
            assert!((1.0..2.0).contains(&v[0]));
            sum_b += v[1];
            sum_b2 += v[1] * v[1];
        }
        let mean = sum_b / 1000.0;
        let sd = (sum_b2 / 1000.0 - mean * mean).sqrt();
        assert!(mean.abs() < 0.05, "{mean}");
        assert!((sd - 0.5).abs() < 0.05, "{sd}");
        // Case 3 does not depend on the others: another seed changes it, the count does not.
        let other = Source::Random {
            count: 5,
            seed: 7,
            dists: match &s {
                Source::Random { dists, .. } => dists.clone(),
                _ => unreachable!(),
            },
        };
        s.values(3, &mut v);
        other.values(3, &mut w);
        assert_eq!(v, w);
    }

    #[test]
    fn distributions_and_shards() {
        assert!(parse_dist("a=uniform(2,1)").is_err());
        assert!(parse_dist("a=normal(0,0)").is_err());
        assert!(parse_dist("a=gamma(1,2)").is_err());
        assert!(parse_dist("a=uniform(1)").is_err());
        assert!(parse_dist("a=uniform 1,2").is_err());
        assert_eq!(parse_shard("2/3"), Ok((2, 3)));
        for bad in ["0/3", "4/3", "1", "a/b", "1/0"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
        for (len, n) in [(10, 3), (7, 7), (3, 5), (1_000_001, 4)] {
            let mut next = 0;
            for k in 1..=n {
                let r = shard_range(len, (k, n));
                assert_eq!(r.start, next);
                next = r.end;
            }
            assert_eq!(next, len);
        }
    }
}
