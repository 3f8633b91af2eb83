//! An NPZ file as `numpy.savez_compressed` writes one: a zip of `.npy` arrays, deflated, that
//! `numpy.load(path, allow_pickle=False)` reads. Strings are fixed-width unicode (`<U…`), never
//! pickled objects, so no reader needs `allow_pickle`.

use std::{
    fs::File,
    io::{BufWriter, Write},
    path::{Path, PathBuf},
};

use anyhow::Context;
use npyz::WriterBuilder;
use zip::{write::SimpleFileOptions, CompressionMethod, ZipWriter};

/// An NPZ being written to `FILE.partial`, renamed to `FILE` by [`Npz::finish`]: a failed
/// export never leaves a half-written training set under the name asked for (and removes the
/// partial file when it stops early).
pub struct Npz {
    /// `None` once finished.
    zip: Option<ZipWriter<BufWriter<File>>>,
    partial: PathBuf,
    path: PathBuf,
}

impl Npz {
    pub fn create(path: &Path) -> anyhow::Result<Npz> {
        let mut name = path.as_os_str().to_owned();
        name.push(".partial");
        let partial = PathBuf::from(name);
        let file = File::create(&partial)
            .with_context(|| format!("cannot create {}", partial.display()))?;
        Ok(Npz {
            zip: Some(ZipWriter::new(BufWriter::new(file))),
            partial,
            path: path.to_owned(),
        })
    }

    /// A numeric or bool array of `shape` (C order); `data` holds its product of items.
    pub fn array<T: npyz::AutoSerialize + Copy>(
        &mut self,
        name: &str,
        shape: &[u64],
        data: &[T],
    ) -> anyhow::Result<()> {
        let bytes = std::mem::size_of_val(data) as u64;
        let zip = self.start(name, bytes)?;
        let mut writer = npyz::WriteOptions::new()
            .default_dtype()
            .shape(shape)
            .writer(zip)
            .begin_nd()?;
        writer.extend(data.iter().copied())?;
        writer.finish().with_context(|| format!("writing {name}"))?;
        Ok(())
    }

    /// A unicode array of `shape` (`<U` as wide as its longest string, at least 1).
    pub fn strings<S: AsRef<str>>(
        &mut self,
        name: &str,
        shape: &[u64],
        data: &[S],
    ) -> anyhow::Result<()> {
        let width = data
            .iter()
            .map(|s| s.as_ref().chars().count())
            .max()
            .unwrap_or(0)
            .max(1);
        let dtype: npyz::TypeStr = format!("<U{width}")
            .parse()
            .with_context(|| format!("the dtype of {name}"))?;
        let zip = self.start(name, (width * 4 * data.len()) as u64)?;
        let mut writer = npyz::WriteOptions::<str>::new()
            .dtype(npyz::DType::Plain(dtype))
            .shape(shape)
            .writer(zip)
            .begin_nd()?;
        for s in data {
            writer.push(s.as_ref())?;
        }
        writer.finish().with_context(|| format!("writing {name}"))?;
        Ok(())
    }

    /// Starts the member `name.npy`; the zip to write it to.
    fn start(
        &mut self,
        name: &str,
        data_bytes: u64,
    ) -> anyhow::Result<&mut ZipWriter<BufWriter<File>>> {
        let partial = &self.partial;
        let zip = self
            .zip
            .as_mut()
            .with_context(|| format!("{} is already finished", partial.display()))?;
        // Zip64 only where a member could pass 4 GiB (the npy header adds a few hundred bytes).
        let options = SimpleFileOptions::default()
            .compression_method(CompressionMethod::Deflated)
            .large_file(data_bytes > u64::from(u32::MAX) - (1 << 20));
        zip.start_file(format!("{name}.npy"), options)
            .with_context(|| format!("cannot write {}", partial.display()))?;
        Ok(zip)
    }

    /// Closes the zip, syncs it and gives it its name.
    pub fn finish(mut self) -> anyhow::Result<()> {
        let context = || format!("cannot write {}", self.partial.display());
        let zip = self.zip.take().with_context(context)?;
        let mut out = zip.finish().with_context(context)?;
        out.flush().with_context(context)?;
        let file = out
            .into_inner()
            .map_err(|e| e.into_error())
            .with_context(context)?;
        file.sync_all().with_context(context)?;
        std::fs::rename(&self.partial, &self.path).with_context(|| {
            format!(
                "cannot rename {} to {}",
                self.partial.display(),
                self.path.display()
            )
        })
    }
}

impl Drop for Npz {
    fn drop(&mut self) {
        if self.zip.is_some() {
            // Stopped before `finish`: what was written is no training set.
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}
