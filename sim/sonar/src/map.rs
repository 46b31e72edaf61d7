//! 2-D pixel maps: PNG, ROS map_server PGM/PNG + YAML, and maps drawn in code.
//!
//! Internally a map is a grid of wall/free pixels, `width × height`, stored row-major with
//! **row 0 at the bottom** (y up, x right, angles counter-clockwise), as in ROS map_server, whose
//! `origin` is the pose of the lower-left pixel. Image files store row 0 at the top; the loaders
//! and writers flip.
//!
//! Pixel conventions:
//! - The paper's maps (section II.D, Fig. 4): "the black area means the vacant space … the area
//!   depicted in the light color expresses the walls and obstacles". Load them with
//!   `free_is_dark = true`: a pixel is free when its grey value is below 128, a wall otherwise.
//! - ROS map_server: white is free. With `negate: 0`, p = (255 − grey)/255 is the occupancy
//!   probability, with `negate: 1`, p = grey/255; p > `occupied_thresh` is a wall, p <
//!   `free_thresh` is free, anything between is unknown. **Unknown pixels are walls here** (the
//!   robot must not drive into space nobody mapped). The paper's black-free maps need `negate: 1`
//!   (NOTES.md, "SOM anchors").

use std::fs;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// Why a map could not be loaded or built.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("cannot read map file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("map image {path} is not a readable PNG: {detail}")]
    Png { path: PathBuf, detail: String },
    #[error("map image {path} is not a readable PGM (P2/P5): {detail}")]
    Pgm { path: PathBuf, detail: String },
    #[error("map YAML {path}, line {line}: {detail}")]
    Yaml { path: PathBuf, line: usize, detail: String },
    #[error("map YAML {path}: {detail}")]
    YamlField { path: PathBuf, detail: String },
    #[error("map image {path} has an unsupported format: {detail}")]
    Unsupported { path: PathBuf, detail: String },
    #[error("map `{name}` has no free pixel the robot could stand on")]
    NoFreeSpace { name: String },
    #[error("map `{name}`: {detail}")]
    Invalid { name: String, detail: String },
}

/// How grey values become walls when no ROS YAML is given.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PixelConvention {
    /// `true`: the paper's convention (free is black, walls are light); `false`: ROS/ordinary
    /// images (free is white, walls are dark).
    pub free_is_dark: bool,
    /// Metres per pixel.
    pub resolution_m: f64,
}

impl PixelConvention {
    /// The paper's maps: black free, light walls. The paper gives no resolution; 0.05 m/pixel is
    /// the ROS default and what the built-in maps use.
    pub const PAPER: PixelConvention = PixelConvention { free_is_dark: true, resolution_m: 0.05 };
}

/// A wall/free pixel map.
#[derive(Debug, Clone, PartialEq)]
pub struct PixelMap {
    pub name: String,
    width: usize,
    height: usize,
    /// Metres per pixel.
    resolution_m: f64,
    /// World pose (x, y, yaw) of the lower-left corner of pixel (0, 0) (ROS `origin`).
    origin: [f64; 3],
    /// Row-major, row 0 at the bottom; `true` = wall.
    wall: Vec<bool>,
}

impl PixelMap {
    /// A map from a wall grid (row 0 at the bottom).
    pub fn from_walls(name: &str, width: usize, height: usize, resolution_m: f64, wall: Vec<bool>) -> Result<PixelMap, MapError> {
        let invalid = |detail: String| MapError::Invalid { name: name.to_string(), detail };
        if width == 0 || height == 0 || width > 20_000 || height > 20_000 {
            return Err(invalid(format!("size {width}×{height} must be 1..=20000 each")));
        }
        if wall.len() != width * height {
            return Err(invalid(format!("{} pixels for a {width}×{height} map", wall.len())));
        }
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return Err(invalid(format!("resolution {resolution_m} m/pixel must be > 0")));
        }
        let map = PixelMap { name: name.to_string(), width, height, resolution_m, origin: [0.0; 3], wall };
        if map.free_count() == 0 {
            return Err(MapError::NoFreeSpace { name: name.to_string() });
        }
        Ok(map)
    }

    /// A map from grey values (row 0 at the **top**, as in image files) with a threshold rule.
    fn from_grey_top_down(name: &str, width: usize, height: usize, resolution_m: f64, grey: &[f64], is_wall: impl Fn(f64) -> bool) -> Result<PixelMap, MapError> {
        let mut wall = vec![false; width * height];
        for r in 0..height {
            let j = height - 1 - r;
            for i in 0..width {
                wall[j * width + i] = is_wall(grey[r * width + i]);
            }
        }
        PixelMap::from_walls(name, width, height, resolution_m, wall)
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    /// Is pixel (i, j) a wall? Pixels outside the map are walls, so a robot never leaves it.
    #[inline]
    pub fn is_wall(&self, i: i64, j: i64) -> bool {
        if i < 0 || j < 0 || i >= self.width as i64 || j >= self.height as i64 {
            return true;
        }
        self.wall[j as usize * self.width + i as usize]
    }

    pub fn set_wall(&mut self, i: usize, j: usize, wall: bool) {
        if i < self.width && j < self.height {
            self.wall[j * self.width + i] = wall;
        }
    }

    pub fn free_count(&self) -> usize {
        self.wall.iter().filter(|w| !**w).count()
    }

    /// The raw wall grid, row 0 at the bottom.
    pub fn walls(&self) -> &[bool] {
        &self.wall
    }

    /// Grey values (row 0 at the top) read with a convention: grey < 128 is "dark", and dark is
    /// a wall unless the convention says free is dark.
    fn from_grey_with(path: &Path, w: usize, h: usize, grey: &[f64], conv: PixelConvention) -> Result<PixelMap, MapError> {
        PixelMap::from_grey_top_down(&file_stem(path), w, h, conv.resolution_m, grey, |g| (g < 128.0) != conv.free_is_dark)
    }

    /// Loads a plain PNG with the given convention (grey < 128 is "dark").
    pub fn load_png(path: &Path, conv: PixelConvention) -> Result<PixelMap, MapError> {
        let (w, h, grey) = read_png_grey(path)?;
        PixelMap::from_grey_with(path, w, h, &grey, conv)
    }

    /// Loads a plain PGM (P2 or P5) with the given convention.
    pub fn load_pgm(path: &Path, conv: PixelConvention) -> Result<PixelMap, MapError> {
        let (w, h, grey) = read_pgm_grey(path)?;
        PixelMap::from_grey_with(path, w, h, &grey, conv)
    }

    /// Loads a ROS map_server map: the YAML and the PGM or PNG image it names (relative to the
    /// YAML's folder).
    pub fn load_ros_yaml(path: &Path) -> Result<PixelMap, MapError> {
        let text = fs::read_to_string(path).map_err(|source| MapError::Io { path: path.to_path_buf(), source })?;
        let meta = RosMapYaml::parse(path, &text)?;
        let dir = path.parent().unwrap_or_else(|| Path::new("."));
        let image = dir.join(&meta.image);
        let ext = image.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        let (w, h, grey) = match ext.as_str() {
            "pgm" => read_pgm_grey(&image)?,
            "png" => read_png_grey(&image)?,
            other => return Err(MapError::Unsupported { path: image.clone(), detail: format!("extension `{other}` (only .pgm and .png are read)") }),
        };
        let name = file_stem(path);
        let mut map = PixelMap::from_grey_top_down(&name, w, h, meta.resolution, &grey, |g| {
            // map_server (ROS 1, image_loader.cpp): p = (255 − v)/255, or v/255 when negated.
            let p = if meta.negate { g / 255.0 } else { (255.0 - g) / 255.0 };
            // Wall when occupied or unknown (only clearly free pixels are free).
            p >= meta.free_thresh
        })?;
        map.origin = meta.origin;
        Ok(map)
    }

    /// Writes the map as an 8-bit grey PNG in the paper's convention (free black, walls light
    /// grey 200), row 0 at the top of the image.
    pub fn write_png(&self, path: &Path) -> Result<(), MapError> {
        let mut rgb = vec![0u8; self.width * self.height * 3];
        for j in 0..self.height {
            let r = self.height - 1 - j;
            for i in 0..self.width {
                let v = if self.wall[j * self.width + i] { 200 } else { 0 };
                let k = (r * self.width + i) * 3;
                rgb[k..k + 3].copy_from_slice(&[v, v, v]);
            }
        }
        write_rgb_png(path, self.width, self.height, &rgb)
    }

    /// Writes the map as a ROS map_server pair `<stem>.pgm` + `<stem>.yaml` (white free, P5).
    pub fn write_ros(&self, yaml_path: &Path) -> Result<(), MapError> {
        let io = |source| MapError::Io { path: yaml_path.to_path_buf(), source };
        let pgm_path = yaml_path.with_extension("pgm");
        let mut bytes = format!("P5\n# biomim {}\n{} {}\n255\n", self.name, self.width, self.height).into_bytes();
        for r in 0..self.height {
            let j = self.height - 1 - r;
            for i in 0..self.width {
                bytes.push(if self.wall[j * self.width + i] { 0 } else { 254 });
            }
        }
        fs::write(&pgm_path, bytes).map_err(io)?;
        let file = pgm_path.file_name().and_then(|f| f.to_str()).unwrap_or("map.pgm");
        let yaml = format!(
            "image: {file}\nresolution: {}\norigin: [{}, {}, {}]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
            self.resolution_m, self.origin[0], self.origin[1], self.origin[2]
        );
        fs::write(yaml_path, yaml).map_err(io)
    }
}

fn file_stem(path: &Path) -> String {
    path.file_stem().and_then(|s| s.to_str()).unwrap_or("map").to_string()
}

/// Reads a PNG (any colour type and depth) into grey values 0..=255, row 0 at the top.
/// Colour pixels become the mean of R, G and B, as ROS map_server does; alpha is ignored.
pub fn read_png_grey(path: &Path) -> Result<(usize, usize, Vec<f64>), MapError> {
    let file = fs::File::open(path).map_err(|source| MapError::Io { path: path.to_path_buf(), source })?;
    let png_err = |e: png::DecodingError| MapError::Png { path: path.to_path_buf(), detail: e.to_string() };
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().map_err(png_err)?;
    let (w, h) = {
        let info = reader.info();
        (info.width as usize, info.height as usize)
    };
    if w == 0 || h == 0 || w > 20_000 || h > 20_000 {
        return Err(MapError::Png { path: path.to_path_buf(), detail: format!("size {w}×{h}") });
    }
    let mut buf = vec![0u8; reader.output_buffer_size()];
    let out = reader.next_frame(&mut buf).map_err(png_err)?;
    let channels = match out.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err(MapError::Unsupported { path: path.to_path_buf(), detail: "indexed colour after expansion".into() }),
    };
    let mut grey = Vec::with_capacity(w * h);
    for r in 0..h {
        let row = &buf[r * out.line_size..];
        for i in 0..w {
            let px = &row[i * channels..i * channels + channels];
            let g = match channels {
                1 | 2 => px[0] as f64,
                _ => (px[0] as f64 + px[1] as f64 + px[2] as f64) / 3.0,
            };
            grey.push(g);
        }
    }
    Ok((w, h, grey))
}

/// Reads a binary (P5) or ASCII (P2) PGM into grey values scaled to 0..=255, row 0 at the top.
pub fn read_pgm_grey(path: &Path) -> Result<(usize, usize, Vec<f64>), MapError> {
    let bytes = fs::read(path).map_err(|source| MapError::Io { path: path.to_path_buf(), source })?;
    parse_pgm(&bytes).map_err(|detail| MapError::Pgm { path: path.to_path_buf(), detail })
}

/// Parses a PGM file (Netpbm spec: magic, whitespace-separated width, height, maxval, `#`
/// comments in the header, then one whitespace byte and the raster).
pub fn parse_pgm(bytes: &[u8]) -> Result<(usize, usize, Vec<f64>), String> {
    let mut pos = 0usize;
    let next_token = |pos: &mut usize| -> Result<String, String> {
        loop {
            while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
                *pos += 1;
            }
            if *pos < bytes.len() && bytes[*pos] == b'#' {
                while *pos < bytes.len() && bytes[*pos] != b'\n' {
                    *pos += 1;
                }
                continue;
            }
            break;
        }
        let start = *pos;
        while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() && bytes[*pos] != b'#' {
            *pos += 1;
        }
        if start == *pos {
            return Err("file ends inside the header".into());
        }
        Ok(String::from_utf8_lossy(&bytes[start..*pos]).into_owned())
    };
    let magic = next_token(&mut pos)?;
    let binary = match magic.as_str() {
        "P5" => true,
        "P2" => false,
        m => return Err(format!("magic `{m}` (want P2 or P5)")),
    };
    let num = |s: String, what: &str| -> Result<usize, String> { s.parse::<usize>().map_err(|_| format!("{what} `{s}` is not a positive integer")) };
    let w = num(next_token(&mut pos)?, "width")?;
    let h = num(next_token(&mut pos)?, "height")?;
    let maxval = num(next_token(&mut pos)?, "maxval")?;
    if w == 0 || h == 0 || w > 20_000 || h > 20_000 {
        return Err(format!("size {w}×{h} must be 1..=20000 each"));
    }
    if maxval == 0 || maxval > 65535 {
        return Err(format!("maxval {maxval} must be 1..=65535"));
    }
    let scale = 255.0 / maxval as f64;
    let n = w * h;
    let mut grey = Vec::with_capacity(n);
    if binary {
        pos += 1; // the single whitespace byte after maxval
        let bpp = if maxval < 256 { 1 } else { 2 };
        let need = n * bpp;
        if bytes.len() < pos + need {
            return Err(format!("raster has {} bytes, {w}×{h} at {bpp} byte(s) a pixel needs {need}", bytes.len().saturating_sub(pos)));
        }
        for k in 0..n {
            let v = if bpp == 1 { bytes[pos + k] as usize } else { (bytes[pos + 2 * k] as usize) << 8 | bytes[pos + 2 * k + 1] as usize };
            if v > maxval {
                return Err(format!("pixel {k} = {v} exceeds maxval {maxval}"));
            }
            grey.push(v as f64 * scale);
        }
    } else {
        for k in 0..n {
            let t = next_token(&mut pos).map_err(|_| format!("raster ends after {k} of {n} pixels"))?;
            let v = num(t, "pixel")?;
            if v > maxval {
                return Err(format!("pixel {k} = {v} exceeds maxval {maxval}"));
            }
            grey.push(v as f64 * scale);
        }
    }
    Ok((w, h, grey))
}

/// The fields of a ROS map_server YAML (ROS wiki, map_server: `image`, `resolution`, `origin`,
/// `occupied_thresh`, `free_thresh`, `negate`, optional `mode`).
#[derive(Debug, Clone, PartialEq)]
pub struct RosMapYaml {
    pub image: String,
    pub resolution: f64,
    pub origin: [f64; 3],
    pub occupied_thresh: f64,
    pub free_thresh: f64,
    pub negate: bool,
}

impl RosMapYaml {
    /// Parses the flat `key: value` YAML map_server writes. Unknown keys, missing required keys,
    /// and values of the wrong type are errors naming the line.
    pub fn parse(path: &Path, text: &str) -> Result<RosMapYaml, MapError> {
        let err = |line: usize, detail: String| MapError::Yaml { path: path.to_path_buf(), line, detail };
        let mut image = None;
        let mut resolution = None;
        let mut origin = None;
        let mut occupied = None;
        let mut free = None;
        let mut negate = None;
        for (k, raw) in text.lines().enumerate() {
            let line = k + 1;
            let content = match raw.find('#') {
                Some(c) => &raw[..c],
                None => raw,
            };
            let content = content.trim();
            if content.is_empty() || content == "---" {
                continue;
            }
            let Some((key, value)) = content.split_once(':') else {
                return Err(err(line, format!("`{content}` is not `key: value`")));
            };
            let key = key.trim();
            let value = value.trim().trim_matches('"').trim_matches('\'');
            let float =
                |v: &str| -> Result<f64, MapError> { v.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| err(line, format!("`{key}: {v}` is not a finite number"))) };
            match key {
                "image" => {
                    if value.is_empty() {
                        return Err(err(line, "`image` is empty".into()));
                    }
                    image = Some(value.to_string());
                }
                "resolution" => resolution = Some(float(value)?),
                "origin" => {
                    let inner = value.strip_prefix('[').and_then(|v| v.strip_suffix(']')).ok_or_else(|| err(line, format!("`origin: {value}` is not `[x, y, yaw]`")))?;
                    let parts: Vec<&str> = inner.split(',').map(str::trim).collect();
                    if parts.len() != 3 {
                        return Err(err(line, format!("`origin` has {} values, want 3", parts.len())));
                    }
                    origin = Some([float(parts[0])?, float(parts[1])?, float(parts[2])?]);
                }
                "occupied_thresh" => occupied = Some(float(value)?),
                "free_thresh" => free = Some(float(value)?),
                "negate" => {
                    negate = Some(match value {
                        "0" | "false" => false,
                        "1" | "true" => true,
                        v => return Err(err(line, format!("`negate: {v}` must be 0 or 1"))),
                    })
                }
                "mode" => {
                    if !(value == "trinary" || value == "scale") {
                        return Err(err(line, format!("`mode: {value}` (only trinary and scale are read)")));
                    }
                }
                other => return Err(err(line, format!("unknown field `{other}`"))),
            }
        }
        let missing = |f: &str| MapError::YamlField { path: path.to_path_buf(), detail: format!("required field `{f}` is missing") };
        let y = RosMapYaml {
            image: image.ok_or_else(|| missing("image"))?,
            resolution: resolution.ok_or_else(|| missing("resolution"))?,
            origin: origin.ok_or_else(|| missing("origin"))?,
            occupied_thresh: occupied.ok_or_else(|| missing("occupied_thresh"))?,
            free_thresh: free.ok_or_else(|| missing("free_thresh"))?,
            negate: negate.ok_or_else(|| missing("negate"))?,
        };
        let bad = |detail: String| MapError::YamlField { path: path.to_path_buf(), detail };
        if y.resolution <= 0.0 {
            return Err(bad(format!("resolution {} must be > 0", y.resolution)));
        }
        if !(0.0..=1.0).contains(&y.free_thresh) || !(0.0..=1.0).contains(&y.occupied_thresh) {
            return Err(bad("thresholds must be in [0, 1]".into()));
        }
        if y.free_thresh > y.occupied_thresh {
            return Err(bad(format!("free_thresh {} is above occupied_thresh {}", y.free_thresh, y.occupied_thresh)));
        }
        Ok(y)
    }
}

/// Writes an 8-bit RGB PNG (row 0 at the top).
pub fn write_rgb_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<(), MapError> {
    let io = |source| MapError::Io { path: path.to_path_buf(), source };
    let enc_err = |e: png::EncodingError| MapError::Png { path: path.to_path_buf(), detail: e.to_string() };
    if rgb.len() != width * height * 3 {
        return Err(MapError::Invalid { name: path.display().to_string(), detail: format!("{} bytes for a {width}×{height} RGB image", rgb.len()) });
    }
    let file = fs::File::create(path).map_err(io)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(enc_err)?;
    writer.write_image_data(rgb).map_err(enc_err)?;
    writer.finish().map_err(enc_err)
}
