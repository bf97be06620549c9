//! The CSV files of run folders (`trajectory.csv`, `reference.csv`), read
//! once for every reader: trajectories as guesses and references, figures,
//! animations.
//!
//! People edit and concatenate these files, so the reader is tolerant where
//! it costs nothing (a byte-order mark, CRLF line ends, blank lines, `#`
//! comment lines, quoted column names, columns in any order, extra columns)
//! and strict where a silent guess would draw the wrong thing (a cell that is
//! not a number, a row with a different number of fields). Errors name the
//! 1-based line and, where there is one, the column. The splitting is the
//! `csv` crate's, so quoted fields (a column name with a comma) read as
//! written.

/// Why a CSV file was not read: the 1-based line at fault where there is
/// one (the header's for a missing column), and what is wrong there.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}{message}", line.map_or(String::new(), |l| format!("line {l}: ")))]
pub struct CsvError {
    pub line: Option<usize>,
    pub message: String,
}

impl CsvError {
    /// At line `line`.
    pub fn at(line: usize, message: impl Into<String>) -> Self {
        CsvError { line: Some(line), message: message.into() }
    }

    /// Of the file as a whole.
    pub fn whole(message: impl Into<String>) -> Self {
        CsvError { line: None, message: message.into() }
    }
}

/// For callers whose errors are messages (the CLI).
impl From<CsvError> for String {
    fn from(e: CsvError) -> Self {
        e.to_string()
    }
}

/// A header of unique column names, then rows of numbers or empty cells.
#[derive(Debug, Clone)]
pub struct CsvTable {
    pub columns: Vec<String>,
    /// `values[column][row]`; `None` for an empty cell. Non-finite numbers
    /// (`inf`, `NaN`) are kept: whether they are an error is the reader's call.
    pub values: Vec<Vec<Option<f64>>>,
    /// The line of the header.
    pub header_line: usize,
    /// The line of each row.
    pub row_lines: Vec<usize>,
}

impl CsvTable {
    pub fn parse(text: &str) -> Result<Self, CsvError> {
        // Stripped before the crate sees it: a `#` right after the mark must
        // still start a comment line.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        // The header is read as a record (for its line number) and field
        // counts are checked here (flexible), so messages name both lines.
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let mut record = csv::StringRecord::new();
        let header_line = next_record(text.as_bytes(), &mut reader, &mut record)?.ok_or(CsvError::whole("the CSV is empty (no header line)"))?;
        let columns: Vec<String> = record.iter().map(|c| c.trim_matches('"').to_string()).collect();
        for (i, c) in columns.iter().enumerate() {
            if c.is_empty() {
                return Err(CsvError::at(header_line, format!("column {} has an empty name", i + 1)));
            }
            if columns[..i].contains(c) {
                return Err(CsvError::at(header_line, format!("column {c:?} appears twice")));
            }
        }
        let mut values = vec![Vec::new(); columns.len()];
        let mut row_lines = vec![];
        while let Some(n) = next_record(text.as_bytes(), &mut reader, &mut record)? {
            if record.len() != columns.len() {
                return Err(CsvError::at(n, format!("{} fields, but the header (line {header_line}) has {}", record.len(), columns.len())));
            }
            for (j, cell) in record.iter().enumerate() {
                let v = if cell.is_empty() {
                    None
                } else {
                    Some(cell.parse::<f64>().map_err(|_| CsvError::at(n, format!("column {:?}: {cell:?} is not a number", columns[j])))?)
                };
                values[j].push(v);
            }
            row_lines.push(n);
        }
        if row_lines.is_empty() {
            return Err(CsvError::whole(format!("no data rows after the header (line {header_line})")));
        }
        Ok(Self { columns, values, header_line, row_lines })
    }

    pub fn rows(&self) -> usize {
        self.row_lines.len()
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    pub fn column(&self, name: &str) -> Option<&[Option<f64>]> {
        self.index(name).map(|i| self.values[i].as_slice())
    }

    /// The indices of `names`, or an error listing every missing one.
    pub fn require(&self, names: &[&str]) -> Result<Vec<usize>, CsvError> {
        let found: Vec<Option<usize>> = names.iter().map(|n| self.index(n)).collect();
        let missing: Vec<&str> = names.iter().zip(&found).filter(|(_, i)| i.is_none()).map(|(n, _)| *n).collect();
        if !missing.is_empty() {
            return Err(CsvError::at(
                self.header_line,
                format!("the header lacks the column(s) {} (it has {})", missing.join(", "), self.columns.join(",")),
            ));
        }
        Ok(found.into_iter().flatten().collect())
    }
}

/// Reads the next record that is not blank or a comment into `record`;
/// its 1-based line, or None at the end. `text` is what `reader` reads.
fn next_record(text: &[u8], reader: &mut csv::Reader<&[u8]>, record: &mut csv::StringRecord) -> Result<Option<usize>, CsvError> {
    loop {
        let before = reader.position().line() as usize;
        if !reader.read_record(record).map_err(|e| CsvError::at(before, e.to_string()))? {
            return Ok(None);
        }
        // The crate skips empty lines and comments that start a line; lines
        // of blanks and indented comments are skipped as they always were.
        let blank = record.len() == 1 && record[0].is_empty();
        if blank || record.get(0).is_some_and(|c| c.starts_with('#')) {
            continue;
        }
        // The record's position is where the read began, before the empty
        // and comment lines the crate skipped: count those to its first line.
        let pos = record.position().expect("a record read from a reader has a position");
        let (mut at, mut line) = (pos.byte() as usize, pos.line() as usize);
        loop {
            match text.get(at) {
                Some(b'\n') => (at, line) = (at + 1, line + 1),
                Some(b'\r') => at += 1,
                Some(b'#') => match text[at..].iter().position(|&b| b == b'\n') {
                    Some(end) => (at, line) = (at + end + 1, line + 1),
                    None => break,
                },
                _ => break,
            }
        }
        return Ok(Some(line));
    }
}

#[cfg(test)]
mod tests {
    use super::CsvTable;

    #[test]
    fn tolerates_what_editors_and_spreadsheets_add() {
        let text = "\u{feff}# a comment\r\n\"t\",x , y\r\n\r\n0,1,\r\n# between rows\n0.5,inf,2\n";
        let t = CsvTable::parse(text).unwrap();
        assert_eq!(t.columns, ["t", "x", "y"]);
        assert_eq!((t.header_line, t.row_lines.clone()), (2, vec![4, 6]));
        assert_eq!(t.column("y").unwrap(), [None, Some(2.0)]);
        assert!(t.column("x").unwrap()[1].is_some_and(f64::is_infinite));
        assert_eq!(t.require(&["y", "t"]).unwrap(), [2, 0]);
    }

    #[test]
    fn quoted_fields_and_indented_comments_read_as_written() {
        // A quoted name may hold a comma; lines of blanks and comments after
        // blanks are skipped as lines starting with `#` are.
        let text = "t,\"a,b\"\n   \n  # note\n0,\" 1.5\"\n\n1,2\n";
        let t = CsvTable::parse(text).unwrap();
        assert_eq!(t.columns, ["t", "a,b"]);
        assert_eq!(t.row_lines, [4, 6]);
        assert_eq!(t.column("a,b").unwrap(), [Some(1.5), Some(2.0)]);
        // A quoted field over two lines is one row, at the line it starts on.
        let t = CsvTable::parse("t,x\n0,\"1\n\"\n1,2\n").unwrap();
        assert_eq!((t.row_lines.clone(), t.column("x").unwrap()), (vec![2, 4], &[Some(1.0), Some(2.0)][..]));
    }

    #[test]
    fn errors_name_the_line_and_column() {
        for (text, needles) in [
            ("", &["empty"][..]),
            ("t,x\n", &["no data rows", "line 1"]),
            ("t,,x\n0,1,2\n", &["line 1", "column 2", "empty name"]),
            ("t,x,t\n0,1,2\n", &["line 1", "\"t\"", "twice"]),
            ("t,x\n0,1\n\n0.1,2,3\n", &["line 4", "3 fields", "has 2"]),
            ("t,x\n0,1\n0.1,1e\n", &["line 3", "\"x\"", "\"1e\""]),
            ("# c\n\nt,x\n0,1\n0.1\n", &["line 5", "1 fields", "(line 3) has 2"]),
            ("\u{feff}t,x\r\n0,1\r\n0,1,2\r\n", &["line 3", "3 fields"]),
        ] {
            let e = CsvTable::parse(text).unwrap_err();
            // The line is a field: a needle "line N" at the message's start is it.
            let line = needles[0].strip_prefix("line ").map(|n| n.parse::<usize>().unwrap());
            assert_eq!(e.line, line, "{text:?}: {e:?}");
            let e = e.to_string();
            for n in needles {
                assert!(e.contains(n), "{text:?}: {e:?} lacks {n:?}");
            }
        }
        let t = CsvTable::parse("t,x\n0,1\n").unwrap();
        let e = t.require(&["t", "y", "z"]).unwrap_err();
        assert_eq!(e.line, Some(1));
        let e = e.to_string();
        assert!(e.contains("line 1") && e.contains("y, z") && e.contains("it has t,x"), "{e}");
    }
}
