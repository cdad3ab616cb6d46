//! Tables: every row type's CSV through one writer, and the trailing mean curves are smoothed with.
//!
//! A row is any `Serialize` struct of numbers, strings, booleans, options and unit enum
//! variants; a nested struct is flattened into its own fields' columns. Booleans are written 0/1
//! and `None` as an empty cell, so each file loads as a numeric table (pandas, numpy, a
//! spreadsheet). Floats are written in their shortest round-trip form.
#![warn(missing_docs)]

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::ser::{self, Impossible};

/// A row type the CSV writer cannot lay out, or a table that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A field is a sequence, map or data-carrying enum variant: it has no single cell.
    #[error("{path}: column {column:?} holds a {what}, which has no single CSV cell")]
    Unsupported {
        /// The table being written.
        path: PathBuf,
        /// The field's name (or `<row>` for the row itself).
        column: String,
        /// What the field holds.
        what: &'static str,
    },
    /// A row's columns differ from the header's.
    #[error("{path}: row {row} has columns {found:?}, the header {header:?}")]
    Ragged {
        /// The table being written.
        path: PathBuf,
        /// Index of the row (0-based, header excluded).
        row: usize,
        /// The header's column names.
        header: Vec<String>,
        /// The row's column names.
        found: Vec<String>,
    },
    /// A row's own `Serialize` implementation failed.
    #[error("a row cannot be serialised: {0}")]
    Custom(String),
    /// The file cannot be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The table being written.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// Writes `rows` to `path` as CSV, the header from the field names of `T::default()` (so an
/// empty table still has its columns).
pub fn write_csv<T: Serialize + Default>(path: &Path, rows: &[T]) -> Result<(), TableError> {
    std::fs::write(path, to_csv(path, rows)?).map_err(|source| TableError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The CSV text [`write_csv`] writes (`path` only names the table in errors).
pub fn to_csv<T: Serialize + Default>(path: &Path, rows: &[T]) -> Result<String, TableError> {
    let header = record(path, &T::default())?.names;
    let mut text = header.join(",");
    text.push('\n');
    for (i, row) in rows.iter().enumerate() {
        let r = record(path, row)?;
        if r.names != header {
            return Err(TableError::Ragged {
                path: path.to_path_buf(),
                row: i,
                header,
                found: r.names,
            });
        }
        text.push_str(&r.cells.join(","));
        text.push('\n');
    }
    Ok(text)
}

/// `v` averaged over a trailing window of `window` entries (fewer at the start).
pub fn trailing_mean(v: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    (0..v.len())
        .map(|i| {
            let lo = i.saturating_sub(window - 1);
            v[lo..=i].iter().sum::<f64>() / (i + 1 - lo) as f64
        })
        .collect()
}

fn record<'p, T: Serialize>(path: &'p Path, row: &T) -> Result<Record<'p>, TableError> {
    let mut r = Record {
        path,
        names: Vec::new(),
        cells: Vec::new(),
        column: None,
    };
    row.serialize(&mut r)?;
    Ok(r)
}

/// One row being laid out: the column names and cells so far, and the field being written.
struct Record<'p> {
    path: &'p Path,
    names: Vec<String>,
    cells: Vec<String>,
    column: Option<&'static str>,
}

impl Record<'_> {
    fn cell(&mut self, text: String) -> Result<(), TableError> {
        let name = self.column.take().unwrap_or("value");
        self.names.push(name.to_string());
        self.cells.push(quoted(text));
        Ok(())
    }

    fn unsupported(&self, what: &'static str) -> TableError {
        TableError::Unsupported {
            path: self.path.to_path_buf(),
            column: self.column.unwrap_or("<row>").to_string(),
            what,
        }
    }
}

/// Quotes a cell that holds a comma, a quote or a line break (RFC 4180).
fn quoted(text: String) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text
    }
}

impl ser::Error for TableError {
    fn custom<M: std::fmt::Display>(msg: M) -> Self {
        TableError::Custom(msg.to_string())
    }
}

macro_rules! display_cells {
    ($($method:ident: $ty:ty),*) => {
        $(fn $method(self, v: $ty) -> Result<(), TableError> {
            self.cell(v.to_string())
        })*
    };
}

impl<'a, 'p> ser::Serializer for &'a mut Record<'p> {
    type Ok = ();
    type Error = TableError;
    type SerializeSeq = Impossible<(), TableError>;
    type SerializeTuple = Impossible<(), TableError>;
    type SerializeTupleStruct = Impossible<(), TableError>;
    type SerializeTupleVariant = Impossible<(), TableError>;
    type SerializeMap = Impossible<(), TableError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = Impossible<(), TableError>;

    display_cells!(
        serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
        serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64,
        serialize_f32: f32, serialize_f64: f64, serialize_char: char, serialize_str: &str
    );

    fn serialize_bool(self, v: bool) -> Result<(), TableError> {
        self.cell(u8::from(v).to_string())
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), TableError> {
        Err(self.unsupported("byte string"))
    }
    fn serialize_none(self) -> Result<(), TableError> {
        self.cell(String::new())
    }
    fn serialize_some<T: ?Sized + Serialize>(self, value: &T) -> Result<(), TableError> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), TableError> {
        self.cell(String::new())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), TableError> {
        self.cell(String::new())
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<(), TableError> {
        self.cell(variant.to_string())
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), TableError> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), TableError> {
        Err(self.unsupported("enum variant with data"))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, TableError> {
        Err(self.unsupported("sequence"))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, TableError> {
        Err(self.unsupported("tuple"))
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleStruct, TableError> {
        Err(self.unsupported("tuple struct"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, TableError> {
        Err(self.unsupported("enum variant with data"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, TableError> {
        Err(self.unsupported("map"))
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, TableError> {
        // A nested struct's fields become columns of their own: its field name is dropped.
        self.column = None;
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, TableError> {
        Err(self.unsupported("enum variant with data"))
    }
}

impl ser::SerializeStruct for &mut Record<'_> {
    type Ok = ();
    type Error = TableError;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), TableError> {
        self.column = Some(key);
        value.serialize(&mut **self)
    }

    fn skip_field(&mut self, _: &'static str) -> Result<(), TableError> {
        Ok(())
    }

    fn end(self) -> Result<(), TableError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize, Default)]
    struct Inner {
        loss: f64,
        kl: f64,
    }

    #[derive(Serialize, Default)]
    #[serde(rename_all = "lowercase")]
    enum Split {
        #[default]
        Train,
        Validation,
    }

    #[derive(Serialize, Default)]
    struct Row {
        step: usize,
        split: Split,
        success: bool,
        name: String,
        #[serde(rename = "return")]
        ret: f64,
        first: Option<usize>,
        stats: Inner,
    }

    #[test]
    fn rows_flatten_into_columns_with_their_serde_names() {
        let rows = [
            Row {
                step: 3,
                split: Split::Validation,
                success: true,
                name: "a, \"b\"".into(),
                ret: 0.1,
                first: Some(7),
                stats: Inner {
                    loss: 1.5,
                    kl: -2.0,
                },
            },
            Row::default(),
        ];
        let text = to_csv(Path::new("t.csv"), &rows).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "step,split,success,name,return,first,loss,kl");
        assert_eq!(lines[1], "3,validation,1,\"a, \"\"b\"\"\",0.1,7,1.5,-2");
        assert_eq!(lines[2], "0,train,0,,0,,0,0");
        assert_eq!(lines.len(), 3);
    }

    #[test]
    fn an_empty_table_keeps_its_header_and_floats_round_trip() {
        let text = to_csv::<Row>(Path::new("t.csv"), &[]).unwrap();
        assert_eq!(text, "step,split,success,name,return,first,loss,kl\n");
        let v = 0.1 + 0.2;
        let row = Row {
            ret: v,
            ..Row::default()
        };
        let text = to_csv(Path::new("t.csv"), &[row]).unwrap();
        let cell = text.lines().nth(1).unwrap().split(',').nth(4).unwrap();
        assert_eq!(cell.parse::<f64>().unwrap(), v);
    }

    #[test]
    fn a_field_without_a_single_cell_is_an_error_naming_it() {
        #[derive(Serialize, Default)]
        struct Bad {
            step: usize,
            history: Vec<f64>,
        }
        let e = to_csv(Path::new("bad.csv"), &[Bad::default()]).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("bad.csv") && text.contains("history"),
            "{text}"
        );
    }

    #[test]
    fn the_trailing_mean_averages_what_is_there() {
        let v = [1.0, 3.0, 5.0, 7.0];
        assert_eq!(trailing_mean(&v, 2), vec![1.0, 2.0, 4.0, 6.0]);
        assert_eq!(trailing_mean(&v, 10), vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(trailing_mean(&v, 1), v.to_vec());
        assert!(trailing_mean(&[], 3).is_empty());
    }
}
