//! safetensors files: written with the header's keys in order (so the same tensors give the
//! same bytes), the data streamed from the caller's slices in blocks (a replay buffer of 1 M
//! transitions is written without a serialised copy of it in memory), atomically so that a
//! failure leaves the previous file in place; read with the `safetensors` crate, through one
//! parse that every file kind shares.

use std::collections::{BTreeMap, HashMap};
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use safetensors::tensor::SafeTensors;

/// A tensor's data.
pub enum Data<'a> {
    /// 32-bit floats, written little-endian.
    F32(&'a [f32]),
    /// Bytes.
    U8(&'a [u8]),
}

impl Data<'_> {
    fn len(&self) -> usize {
        match self {
            Data::F32(v) => v.len(),
            Data::U8(v) => v.len(),
        }
    }

    fn dtype_and_width(&self) -> (&'static str, usize) {
        match self {
            Data::F32(_) => ("F32", 4),
            Data::U8(_) => ("U8", 1),
        }
    }
}

/// One named tensor.
pub struct Tensor<'a> {
    /// Its name in the file.
    pub name: String,
    /// Its shape; the product must equal the data's length.
    pub shape: Vec<usize>,
    /// Its values.
    pub data: Data<'a>,
}

impl<'a> Tensor<'a> {
    /// A float tensor of `shape` holding `values`.
    pub fn f32(name: impl Into<String>, shape: Vec<usize>, values: &'a [f32]) -> Self {
        Self { name: name.into(), shape, data: Data::F32(values) }
    }

    /// A byte tensor of `shape` holding `values`.
    pub fn u8(name: impl Into<String>, shape: Vec<usize>, values: &'a [u8]) -> Self {
        Self { name: name.into(), shape, data: Data::U8(values) }
    }
}

/// The header: `__metadata__` and every tensor's dtype, shape and byte range, keys sorted
/// (serde_json's map is ordered), padded with spaces to a multiple of 8 as the format asks.
fn header(tensors: &[Tensor<'_>], meta: &BTreeMap<String, String>) -> Vec<u8> {
    let mut h = serde_json::Map::new();
    h.insert("__metadata__".into(), serde_json::json!(meta));
    let mut offset = 0usize;
    for t in tensors {
        let (dtype, width) = t.data.dtype_and_width();
        let n = t.data.len();
        assert_eq!(n, t.shape.iter().product::<usize>(), "tensor `{}`: shape and data", t.name);
        h.insert(
            t.name.clone(),
            serde_json::json!({ "dtype": dtype, "shape": t.shape, "data_offsets": [offset, offset + n * width] }),
        );
        offset += n * width;
    }
    let mut text = serde_json::to_vec(&h).expect("a JSON map serialises");
    while !text.len().is_multiple_of(8) {
        text.push(b' ');
    }
    text
}

/// Writes a safetensors file to `w`.
pub fn write(
    w: &mut impl Write,
    tensors: &[Tensor<'_>],
    meta: &BTreeMap<String, String>,
) -> std::io::Result<()> {
    let text = header(tensors, meta);
    w.write_all(&(text.len() as u64).to_le_bytes())?;
    w.write_all(&text)?;
    let mut chunk = Vec::with_capacity(1 << 16);
    for t in tensors {
        match &t.data {
            Data::U8(v) => w.write_all(v)?,
            Data::F32(v) => {
                for block in v.chunks(1 << 14) {
                    chunk.clear();
                    chunk.extend(block.iter().flat_map(|x| x.to_le_bytes()));
                    w.write_all(&chunk)?;
                }
            }
        }
    }
    Ok(())
}

/// The file's bytes in memory.
pub fn to_bytes(tensors: &[Tensor<'_>], meta: &BTreeMap<String, String>) -> Vec<u8> {
    let mut out = Vec::new();
    write(&mut out, tensors, meta).expect("writing to memory does not fail");
    out
}

/// A write that failed, naming the file it was for.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path} (the previous file, if any, is unchanged)")]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// The cause.
    #[source]
    pub source: std::io::Error,
}

/// Writes the file atomically: to `<path>.tmp`, flushed to disk, then renamed over `path`, so
/// that a crash or a kill at any moment leaves either the old file or the new one. When
/// anything fails (a full or read-only disk) the temporary file is removed.
pub fn write_atomic(
    path: &Path,
    tensors: &[Tensor<'_>],
    meta: &BTreeMap<String, String>,
) -> Result<(), WriteError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let attempt = || -> std::io::Result<()> {
        let file = std::fs::File::create(&tmp)?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        write(&mut w, tensors, meta)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // The rename itself reaches the disk with the directory.
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::File::open(dir)?.sync_all()?;
        }
        Ok(())
    };
    attempt().map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        WriteError { path: path.to_path_buf(), source }
    })
}

/// The tensors and metadata of a safetensors file's bytes; a file that is not one, or is cut
/// short, is "truncated or corrupt".
pub fn parse(bytes: &[u8]) -> Result<(SafeTensors<'_>, HashMap<String, String>), String> {
    let corrupt = |e: safetensors::SafeTensorError| format!("truncated or corrupt ({e})");
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(corrupt)?;
    let st = SafeTensors::deserialize(bytes).map_err(corrupt)?;
    Ok((st, header.metadata().clone().unwrap_or_default()))
}

/// Reads only a file's metadata (the header), not its tensors.
pub fn read_metadata(path: &Path) -> std::io::Result<BTreeMap<String, String>> {
    let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidData, m);
    let mut f = std::fs::File::open(path)?;
    let mut n = [0u8; 8];
    f.read_exact(&mut n).map_err(|_| bad("truncated: no header".into()))?;
    let n = u64::from_le_bytes(n);
    if n > 100_000_000 {
        return Err(bad(format!("header of {n} bytes: not a safetensors file")));
    }
    let mut text = vec![0u8; n as usize];
    f.read_exact(&mut text).map_err(|_| bad("truncated header".into()))?;
    let v: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| bad(format!("corrupt header ({e})")))?;
    let meta = v.get("__metadata__").and_then(|m| m.as_object()).cloned().unwrap_or_default();
    Ok(meta.into_iter().filter_map(|(k, v)| v.as_str().map(|s| (k, s.to_string()))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use safetensors::tensor::Dtype;

    #[test]
    fn written_files_read_back_with_the_safetensors_crate() {
        let a = [1.0f32, -2.5, 3.25, 4.0];
        let c = [7u8, 0, 1];
        let meta: BTreeMap<String, String> =
            [("z".to_string(), "last".to_string()), ("a".into(), "first".into())].into();
        let tensors = [Tensor::f32("x", vec![2, 2], &a), Tensor::u8("flags", vec![3], &c)];
        let bytes = to_bytes(&tensors, &meta);
        assert_eq!(bytes, to_bytes(&tensors, &meta), "deterministic");
        let st = SafeTensors::deserialize(&bytes).unwrap();
        let x = st.tensor("x").unwrap();
        assert_eq!((x.dtype(), x.shape()), (Dtype::F32, &[2usize, 2][..]));
        let back: Vec<f32> =
            x.data().chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(back, vec![1.0, -2.5, 3.25, 4.0]);
        assert_eq!(st.tensor("flags").unwrap().data(), &c);
        let (_, h) = SafeTensors::read_metadata(&bytes).unwrap();
        assert_eq!(h.metadata().as_ref().unwrap().get("a").unwrap(), "first");

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.safetensors");
        write_atomic(&path, &tensors, &meta).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
        assert_eq!(read_metadata(&path).unwrap(), meta);
        assert!(!dir.path().join("t.safetensors.tmp").exists());
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.safetensors");
        std::fs::write(&path, b"old").unwrap();
        // The temporary's name is taken by a directory: creating it fails.
        std::fs::create_dir(dir.path().join("t.safetensors.tmp")).unwrap();
        let e = write_atomic(&path, &[], &BTreeMap::new()).unwrap_err();
        assert!(e.to_string().contains("t.safetensors"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
    }
}
