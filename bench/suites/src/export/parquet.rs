//! Parquet, by Apache Arrow's `parquet` crate (its column writer, no Arrow arrays): one
//! REQUIRED column per field, DOUBLE for f64, INT64 annotated UINT64 and INT32 annotated
//! UINT32 for the integers (unsigned values stored bit for bit, as the format defines),
//! BYTE_ARRAY annotated STRING for text (`/fault`'s `channel` and `kind`), zstd
//! pages, row groups of [`ROW_GROUP`] rows, and the topic and the units (a JSON object) in the
//! file's key-value metadata `qcbench.topic` and `qcbench.units`.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use parquet::basic::{Compression, ZstdLevel};
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int32Type, Int64Type};
use parquet::errors::ParquetError;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::parser::parse_message_type;

use qc_log::columns::{Table, Values};

/// Rows per row group (a reader holds at most one row group of a column at a time).
pub(super) const ROW_GROUP: usize = 1 << 17;

/// The Parquet schema of a table, in the format's message-type text.
fn message_type(t: &Table) -> String {
    let fields: String = t
        .columns
        .iter()
        .map(|c| match c.values {
            Values::F64(_) => format!("REQUIRED DOUBLE {}; ", c.name),
            Values::U64(_) => format!("REQUIRED INT64 {} (INTEGER(64,false)); ", c.name),
            Values::U32(_) => format!("REQUIRED INT32 {} (INTEGER(32,false)); ", c.name),
            Values::Str(_) => format!("REQUIRED BYTE_ARRAY {} (STRING); ", c.name),
        })
        .collect();
    format!("message {} {{ {fields}}}", t.stem())
}

fn properties(t: &Table) -> Result<WriterProperties, ParquetError> {
    let units: serde_json::Map<String, serde_json::Value> = t
        .columns
        .iter()
        .map(|c| (c.name.to_string(), c.unit.clone().into()))
        .collect();
    Ok(WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(1)?))
        .set_created_by(format!("qcbench {}", env!("CARGO_PKG_VERSION")))
        .set_key_value_metadata(Some(vec![
            KeyValue::new("qcbench.topic".into(), t.topic.to_string()),
            KeyValue::new(
                "qcbench.units".into(),
                serde_json::Value::Object(units).to_string(),
            ),
        ]))
        .build())
}

pub(super) fn write_table(t: &Table, path: &Path) -> Result<(), ParquetError> {
    let schema = Arc::new(parse_message_type(&message_type(t))?);
    let file = File::create(path).map_err(|e| ParquetError::External(Box::new(e)))?;
    let mut w = SerializedFileWriter::new(file, schema, Arc::new(properties(t)?))?;
    let rows = t.rows();
    // At least one row group, so that an empty table still has its schema and columns.
    for g in 0..rows.div_ceil(ROW_GROUP).max(1) {
        let (start, end) = (g * ROW_GROUP, ((g + 1) * ROW_GROUP).min(rows));
        let mut rg = w.next_row_group()?;
        for c in &t.columns {
            let Some(mut col) = rg.next_column()? else {
                return Err(ParquetError::General(format!(
                    "no column writer for {}",
                    c.name
                )));
            };
            match &c.values {
                Values::F64(v) => {
                    col.typed::<DoubleType>()
                        .write_batch(&v[start..end], None, None)?;
                }
                Values::U64(v) => {
                    // UINT64 is stored as INT64 with the same bits.
                    let bits: Vec<i64> = v[start..end].iter().map(|&x| x as i64).collect();
                    col.typed::<Int64Type>().write_batch(&bits, None, None)?;
                }
                Values::U32(v) => {
                    let bits: Vec<i32> = v[start..end].iter().map(|&x| x as i32).collect();
                    col.typed::<Int32Type>().write_batch(&bits, None, None)?;
                }
                Values::Str(v) => {
                    let text: Vec<ByteArray> = v[start..end]
                        .iter()
                        .map(|s| ByteArray::from(s.as_bytes().to_vec()))
                        .collect();
                    col.typed::<ByteArrayType>()
                        .write_batch(&text, None, None)?;
                }
            }
            col.close()?;
        }
        rg.close()?;
    }
    w.close()?;
    Ok(())
}
