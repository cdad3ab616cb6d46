//! Rendered frames to files: PNG stills, GIF animations, and MP4 through `ffmpeg` when it is
//! installed. Every file is written beside its destination and renamed into place when
//! complete, so a failed or interrupted write never leaves half a file under the final name.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use crate::mujoco::Frame;

/// Why frames could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// A file could not be created, written, read or renamed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS's error.
        #[source]
        source: std::io::Error,
    },
    /// The encoder or decoder refused the data.
    #[error("{path}: {message}")]
    Codec {
        /// The file.
        path: PathBuf,
        /// What the codec said.
        message: String,
    },
    /// The output's extension names no format this writer knows.
    #[error("{path}: write .gif or .mp4 (got {found:?})")]
    Format {
        /// The file asked for.
        path: PathBuf,
        /// Its extension.
        found: String,
    },
    /// MP4 needs the `ffmpeg` program, which could not be started.
    #[error(
        "{path}: MP4 is encoded by `{program}`, which could not be started ({source}); install ffmpeg (apt-get install ffmpeg) or write a .gif"
    )]
    NoFfmpeg {
        /// The file asked for.
        path: PathBuf,
        /// The program tried.
        program: String,
        /// Why it did not start.
        #[source]
        source: std::io::Error,
    },
    /// A frame of another size than the video's first.
    #[error("{path}: frame {index} is {found:?}, the video is {expected:?}")]
    FrameSize {
        /// The file.
        path: PathBuf,
        /// The frame's index.
        index: usize,
        /// The video's size (width, height).
        expected: (usize, usize),
        /// The frame's.
        found: (usize, usize),
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> VideoError + '_ {
    move |source| VideoError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn codec(path: &Path, e: impl std::fmt::Display) -> VideoError {
    VideoError::Codec {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The temporary name a file is written under before it is renamed to `path`.
fn partial(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

fn create(path: &Path) -> Result<BufWriter<File>, VideoError> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        crate::files::create_dir_all(parent).map_err(io(parent))?;
    }
    let temporary = partial(path);
    let file = File::create(&temporary).map_err(io(&temporary))?;
    Ok(BufWriter::new(file))
}

fn commit(path: &Path) -> Result<(), VideoError> {
    std::fs::rename(partial(path), path).map_err(io(path))
}

/// Writes one frame as an 8-bit RGB PNG.
pub fn write_png(frame: &Frame, path: &Path) -> Result<(), VideoError> {
    let out = create(path)?;
    let mut encoder = png::Encoder::new(out, frame.width as u32, frame.height as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| codec(path, e))?;
    writer
        .write_image_data(&frame.rgb)
        .map_err(|e| codec(path, e))?;
    writer.finish().map_err(|e| codec(path, e))?;
    commit(path)
}

/// Reads an 8-bit RGB (or RGBA, alpha dropped) PNG.
pub fn read_png(path: &Path) -> Result<Frame, VideoError> {
    let file = File::open(path).map_err(io(path))?;
    let mut reader = png::Decoder::new(BufReader::new(file))
        .read_info()
        .map_err(|e| codec(path, e))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| codec(path, e))?;
    let channels = match (info.color_type, info.bit_depth) {
        (png::ColorType::Rgb, png::BitDepth::Eight) => 3,
        (png::ColorType::Rgba, png::BitDepth::Eight) => 4,
        other => return Err(codec(path, format!("{other:?} PNG: expected 8-bit RGB"))),
    };
    let rgb = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    Ok(Frame {
        width: info.width as usize,
        height: info.height as usize,
        rgb,
    })
}

/// The smallest rectangle (x, y, width, height) holding every pixel where `b` differs from
/// `a` (one pixel when none does: GIF frames cannot be empty).
fn changed_rect(a: &Frame, b: &Frame) -> (usize, usize, usize, usize) {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for y in 0..b.height {
        for x in 0..b.width {
            if a.pixel(x, y) != b.pixel(x, y) {
                (x0, y0) = (x0.min(x), y0.min(y));
                (x1, y1) = (x1.max(x), y1.max(y));
            }
        }
    }
    if x0 == usize::MAX {
        return (0, 0, 1, 1);
    }
    (x0, y0, x1 - x0 + 1, y1 - y0 + 1)
}

/// The RGB bytes of a rectangle of `frame`.
fn crop(frame: &Frame, x: usize, y: usize, w: usize, h: usize) -> Vec<u8> {
    (y..y + h)
        .flat_map(|row| {
            let start = 3 * (row * frame.width + x);
            frame.rgb[start..start + 3 * w].iter().copied()
        })
        .collect()
}

enum Sink {
    Gif(Box<gif::Encoder<BufWriter<File>>>),
    Mp4(Child),
}

/// An animation written frame by frame: GIF (palette per frame) or MP4 (H.264 by `ffmpeg`).
pub struct VideoWriter {
    path: PathBuf,
    sink: Option<Sink>,
    size: Option<(usize, usize)>,
    frames: usize,
    fps: f64,
    ffmpeg: String,
    /// The last GIF frame, which the next one is stored as a change of.
    last: Option<Frame>,
}

impl VideoWriter {
    /// A video at `path` (`.gif` or `.mp4`) playing `fps` frames a second.
    pub fn create(path: &Path, fps: f64) -> Result<Self, VideoError> {
        Self::create_with(path, fps, "ffmpeg")
    }

    /// As [`VideoWriter::create`], encoding MP4 with the given `ffmpeg` program.
    pub fn create_with(path: &Path, fps: f64, ffmpeg: &str) -> Result<Self, VideoError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if ext != "gif" && ext != "mp4" {
            return Err(VideoError::Format {
                path: path.to_path_buf(),
                found: ext,
            });
        }
        // GIF delays are whole centiseconds, and viewers slow delays under 2 to 10.
        if !(fps > 0.0 && fps <= 50.0) {
            return Err(codec(
                path,
                format!("{fps} frames a second: expected (0, 50]"),
            ));
        }
        if ext == "mp4" {
            // Found out before any frame is rendered, not after an episode.
            Command::new(ffmpeg)
                .arg("-version")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .map_err(|source| VideoError::NoFfmpeg {
                    path: path.to_path_buf(),
                    program: ffmpeg.to_string(),
                    source,
                })?;
        }
        Ok(VideoWriter {
            path: path.to_path_buf(),
            sink: None,
            size: None,
            frames: 0,
            fps,
            ffmpeg: ffmpeg.to_string(),
            last: None,
        })
    }

    fn open(&mut self, w: usize, h: usize) -> Result<Sink, VideoError> {
        let path = &self.path;
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("gif"))
        {
            let (w16, h16) = (u16::try_from(w), u16::try_from(h));
            let (Ok(w16), Ok(h16)) = (w16, h16) else {
                return Err(codec(
                    path,
                    format!("{w}x{h} is larger than GIF's 65535 a side"),
                ));
            };
            let mut encoder =
                gif::Encoder::new(create(path)?, w16, h16, &[]).map_err(|e| codec(path, e))?;
            encoder
                .set_repeat(gif::Repeat::Infinite)
                .map_err(|e| codec(path, e))?;
            return Ok(Sink::Gif(Box::new(encoder)));
        }
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            crate::files::create_dir_all(parent).map_err(io(parent))?;
        }
        let child = Command::new(&self.ffmpeg)
            .args([
                "-loglevel",
                "error",
                "-y",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
            ])
            .args(["-s", &format!("{w}x{h}"), "-r", &format!("{}", self.fps)])
            .args([
                "-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-f", "mp4",
            ])
            // H.264 in 4:2:0 needs even sides.
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
            .arg(partial(path))
            .stdin(Stdio::piped())
            .spawn()
            .map_err(|source| VideoError::NoFfmpeg {
                path: path.clone(),
                program: self.ffmpeg.clone(),
                source,
            })?;
        Ok(Sink::Mp4(child))
    }

    /// Appends a frame; every frame has the first one's size.
    pub fn push(&mut self, frame: &Frame) -> Result<(), VideoError> {
        let size = (frame.width, frame.height);
        match self.size {
            None => {
                self.sink = Some(self.open(frame.width, frame.height)?);
                self.size = Some(size);
            }
            Some(expected) if expected != size => {
                return Err(VideoError::FrameSize {
                    path: self.path.clone(),
                    index: self.frames,
                    expected,
                    found: size,
                });
            }
            Some(_) => {}
        }
        let path = &self.path;
        match self.sink.as_mut().expect("opened above") {
            Sink::Gif(encoder) => {
                // Only the rectangle that changed since the last frame is stored (the rest
                // is kept on screen), which shrinks a mostly static scene several times over.
                let (x, y, w, h) = match &self.last {
                    Some(last) => changed_rect(last, frame),
                    None => (0, 0, frame.width, frame.height),
                };
                let rgb = crop(frame, x, y, w, h);
                let mut f = gif::Frame::from_rgb_speed(w as u16, h as u16, &rgb, 10);
                f.left = x as u16;
                f.top = y as u16;
                f.dispose = gif::DisposalMethod::Keep;
                f.delay = (100.0 / self.fps).round().max(2.0) as u16;
                encoder.write_frame(&f).map_err(|e| codec(path, e))?;
                self.last = Some(frame.clone());
            }
            Sink::Mp4(child) => {
                let stdin = child.stdin.as_mut().expect("stdin piped");
                stdin.write_all(&frame.rgb).map_err(io(path))?;
            }
        }
        self.frames += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Completes the file and moves it to its name; a video without frames is an error.
    pub fn finish(mut self) -> Result<PathBuf, VideoError> {
        let path = self.path.clone();
        match self.sink.take() {
            None => Err(codec(&path, "no frames to write")),
            Some(Sink::Gif(encoder)) => {
                let mut out = encoder.into_inner().map_err(io(&path))?;
                out.flush().map_err(io(&path))?;
                drop(out);
                commit(&path)?;
                Ok(path)
            }
            Some(Sink::Mp4(mut child)) => {
                drop(child.stdin.take());
                let status = child.wait().map_err(io(&path))?;
                if !status.success() {
                    return Err(codec(&path, format!("ffmpeg ended with {status}")));
                }
                commit(&path)?;
                Ok(path)
            }
        }
    }
}

impl Drop for VideoWriter {
    /// A video dropped before `finish` (an error, a panic) leaves no partial file and no
    /// encoder running.
    fn drop(&mut self) {
        if let Some(sink) = self.sink.take() {
            if let Sink::Mp4(mut child) = sink {
                let _ = child.kill();
                let _ = child.wait();
            } else {
                drop(sink);
            }
            let _ = std::fs::remove_file(partial(&self.path));
        }
    }
}
