//! The table of a sweep: its columns, one row per case (docs/sweeps.md#the-table), and the
//! header that identifies the sweep a file belongs to (so that `mechgen sweep merge` can check
//! its shards).
//!
//! A CSV table starts with comment lines (`# key: value`; `pandas.read_csv(f, comment="#")`,
//! polars' `comment_prefix="#"`, DuckDB's `comment = '#'`), then the column names, then the rows
//! in case order.

use mechgen_driver::text::csv_number;
use mechgen_runtime::ModelInfo;
use std::io::{self, BufRead, Write};

/// The type of a column's cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Int,
    Float,
    Text,
}

/// A cell; `Empty` where the run has no such value (a failed run's final state, a fifth event
/// of a run with four).
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Int(u64),
    Float(f64),
    Text(String),
    Empty,
}

impl Cell {
    fn csv(&self) -> String {
        match self {
            Cell::Int(v) => v.to_string(),
            Cell::Float(v) => csv_number(*v),
            Cell::Text(s) => s.clone(),
            Cell::Empty => String::new(),
        }
    }

    /// The cell as a number, if it is one (a heat map's value).
    pub fn number(&self) -> Option<f64> {
        match *self {
            Cell::Int(v) => Some(v as f64),
            Cell::Float(v) => Some(v),
            _ => None,
        }
    }
}

/// The columns of a sweep's table for model `info`, varying `varied`, with `events` events a row.
pub fn columns(info: &ModelInfo, varied: &[String], events: usize) -> Vec<(String, Kind)> {
    let mut c: Vec<(String, Kind)> = vec![("case".into(), Kind::Int)];
    c.extend(varied.iter().map(|n| (n.clone(), Kind::Float)));
    for (name, kind) in [
        ("status", Kind::Text),
        ("message", Kind::Text),
        ("start_mode", Kind::Text),
        ("final_mode", Kind::Text),
        ("t_final", Kind::Float),
        ("steps", Kind::Int),
        ("rhs_evals", Kind::Int),
        ("events", Kind::Int),
    ] {
        c.push((name.into(), kind));
    }
    for k in 1..=events {
        c.push((format!("event{k}.t"), Kind::Float));
        c.push((format!("event{k}.kind"), Kind::Text));
        c.push((format!("event{k}.contact"), Kind::Text));
        c.extend(info.coordinates.iter().map(|q| (format!("event{k}.q.{q}"), Kind::Float)));
    }
    c.extend(info.coordinates.iter().map(|q| (format!("final.q.{q}"), Kind::Float)));
    c.extend(info.velocities.iter().map(|u| (format!("final.u.{u}"), Kind::Float)));
    c.extend(info.outputs.iter().map(|o| (format!("final.{o}"), Kind::Float)));
    c.push(("max_position_residual".into(), Kind::Float));
    c.push(("max_velocity_residual".into(), Kind::Float));
    c.push(("wall_s".into(), Kind::Float));
    c
}

/// What identifies a sweep, written at the top of each of its files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    pub model: String,
    /// The settings of every run, as text.
    pub options: String,
    /// The cases of the whole sweep.
    pub cases: usize,
    /// A hash of the model, the options and the case list.
    pub id: String,
    /// Which shard this file is (`(1, 1)`: the whole sweep), and its cases.
    pub shard: (usize, usize),
    pub range: (usize, usize),
}

impl Header {
    /// The comment lines.
    pub fn lines(&self) -> Vec<String> {
        vec![
            "# mechgen sweep".into(),
            format!("# model: {}", self.model),
            format!("# options: {}", self.options),
            format!("# cases: {}", self.cases),
            format!("# sweep id: {}", self.id),
            format!(
                "# shard: {}/{} (cases {}..{})",
                self.shard.0, self.shard.1, self.range.0, self.range.1
            ),
        ]
    }

    /// The header of a file (its comment lines, up to the column names), or why it is not one of
    /// a sweep's files.
    pub fn parse(lines: &[String]) -> Result<Header, String> {
        let get = |key: &str| -> Result<&str, String> {
            let prefix = format!("# {key}: ");
            lines
                .iter()
                .find_map(|l| l.strip_prefix(prefix.as_str()))
                .ok_or_else(|| format!("no '# {key}:' line (not a table of mechgen sweep)"))
        };
        if lines.first().map(String::as_str) != Some("# mechgen sweep") {
            return Err(
                "does not begin with '# mechgen sweep' (not a table of mechgen sweep)".into()
            );
        }
        let number = |s: &str, key: &str| {
            s.trim().parse::<usize>().map_err(|_| format!("bad '# {key}:' line: '{s}'"))
        };
        let shard = get("shard")?;
        let bad_shard = || format!("bad '# shard:' line: '{shard}'");
        let (kn, range) = shard.split_once(" (cases ").ok_or_else(bad_shard)?;
        let (k, n) = kn.split_once('/').ok_or_else(bad_shard)?;
        let (a, b) =
            range.strip_suffix(')').and_then(|r| r.split_once("..")).ok_or_else(bad_shard)?;
        Ok(Header {
            model: get("model")?.to_string(),
            options: get("options")?.to_string(),
            cases: number(get("cases")?, "cases")?,
            id: get("sweep id")?.to_string(),
            shard: (number(k, "shard")?, number(n, "shard")?),
            range: (number(a, "shard")?, number(b, "shard")?),
        })
    }
}

/// Writes a table as CSV: `header`'s lines, the column names, then `rows` as they come.
pub struct CsvTable<W: Write> {
    out: csv::Writer<W>,
}

impl<W: Write> CsvTable<W> {
    pub fn new(mut out: W, header: &Header, columns: &[(String, Kind)]) -> io::Result<Self> {
        write_header(&mut out, header)?;
        let mut out = csv::WriterBuilder::new().from_writer(out);
        out.write_record(columns.iter().map(|c| c.0.as_str())).map_err(io::Error::other)?;
        Ok(Self { out })
    }

    pub fn row(&mut self, cells: &[Cell]) -> io::Result<()> {
        self.out.write_record(cells.iter().map(Cell::csv)).map_err(io::Error::other)
    }

    /// Flushes and gives the writer back.
    pub fn finish(self) -> io::Result<W> {
        self.out.into_inner().map_err(|e| e.into_error())
    }
}

/// Writes the comment lines of `header`.
pub fn write_header(out: &mut impl Write, header: &Header) -> io::Result<()> {
    for line in header.lines() {
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// Reads the comment lines at the top of a table and parses them, leaving `reader` at the
/// column names.
pub fn read_header(reader: &mut impl BufRead) -> Result<Header, String> {
    let mut comments = Vec::new();
    // Bounded: a file that is not a table does not make this read without end.
    while comments.len() < 64
        && reader.fill_buf().map_err(|e| e.to_string())?.first() == Some(&b'#')
    {
        let mut line = String::new();
        reader.read_line(&mut line).map_err(|e| e.to_string())?;
        comments.push(line.trim_end_matches(['\n', '\r']).to_string());
    }
    Header::parse(&comments)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_reads_back() {
        let h = Header {
            model: "m".into(),
            options: "t_end=1; x".into(),
            cases: 10,
            id: "abc".into(),
            shard: (2, 3),
            range: (3, 6),
        };
        assert_eq!(Header::parse(&h.lines()), Ok(h.clone()));
        assert!(Header::parse(&h.lines()[1..]).is_err());
        let columns = vec![("case".to_string(), Kind::Int), ("message".to_string(), Kind::Text)];
        let mut t = CsvTable::new(Vec::new(), &h, &columns).unwrap();
        t.row(&[Cell::Int(3), Cell::Text("a, \"quoted\"\nmessage".into())]).unwrap();
        t.row(&[Cell::Int(4), Cell::Empty]).unwrap();
        let bytes = t.finish().unwrap();
        let mut reader = &bytes[..];
        assert_eq!(read_header(&mut reader), Ok(h));
        let mut csv = csv::Reader::from_reader(reader);
        assert_eq!(csv.headers().unwrap(), vec!["case", "message"]);
        let rows: Vec<csv::StringRecord> = csv.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 2);
        assert_eq!(&rows[0][1], "a, \"quoted\"\nmessage");
        assert_eq!(&rows[1][1], "");
        assert!(read_header(&mut &b"case,x\n1,2\n"[..]).is_err());
    }
}
