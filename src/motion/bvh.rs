//! BVH (Biovision hierarchy) motion files: the joint tree with rest offsets and channels, the
//! frames, and forward kinematics.
//!
//! Conventions (as written by the CMU/cgspeed conversions): angles in degrees; a joint's local
//! rotation is the product of its rotation channels in the order listed (e.g. `Zrotation
//! Yrotation Xrotation` → Rz·Ry·Rx); a joint's world transform is parent · T(offset) · R (root:
//! T(position) · R). In the rest pose every rotation is the identity, so the offsets are the
//! rest pose's bone vectors in world axes.

use crate::error::{Error, Result};
use glam::{DMat3, DVec3};
use std::path::Path;

/// One channel of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// Translation along x, y, z.
    Xposition,
    /// See `Xposition`.
    Yposition,
    /// See `Xposition`.
    Zposition,
    /// Rotation about x, y, z (degrees).
    Xrotation,
    /// See `Xrotation`.
    Yrotation,
    /// See `Xrotation`.
    Zrotation,
}

/// A joint of the hierarchy (end sites are not joints).
#[derive(Clone, Debug)]
pub struct BvhJoint {
    /// Name.
    pub name: String,
    /// Parent joint index (parents come first); `None` for the root.
    pub parent: Option<usize>,
    /// Rest offset from the parent (world axes).
    pub offset: DVec3,
    /// Channels, in file order.
    pub channels: Vec<Channel>,
    /// Index of this joint's first channel in a frame's values.
    pub first: usize,
}

/// A parsed BVH file.
#[derive(Clone, Debug)]
pub struct Bvh {
    /// Joints, parents first.
    pub joints: Vec<BvhJoint>,
    /// Frames × channel values.
    pub frames: Vec<Vec<f64>>,
    /// Seconds per frame.
    pub frame_time: f64,
}

impl Bvh {
    /// Reads and parses `path`.
    pub fn load(path: &Path) -> Result<Bvh> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
        Bvh::parse(&text, path)
    }

    /// Parses BVH text; `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Bvh> {
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
        let hierarchy = parse_hierarchy(&mut lines, path)?;
        let motion = parse_motion(lines, &hierarchy, path)?;
        Ok(Bvh {
            joints: hierarchy.joints,
            frames: motion.frames,
            frame_time: motion.frame_time,
        })
    }

    /// Index of the joint called `name`.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// World rotations and positions of every joint at `frame` (root translation included).
    pub fn pose(&self, frame: usize) -> (Vec<DMat3>, Vec<DVec3>) {
        let vals = &self.frames[frame];
        let mut rot = Vec::with_capacity(self.joints.len());
        let mut pos = Vec::with_capacity(self.joints.len());
        for j in &self.joints {
            let mut local = DMat3::IDENTITY;
            let mut t = DVec3::ZERO;
            for (c, &ch) in j.channels.iter().enumerate() {
                let v = vals[j.first + c];
                match ch {
                    Channel::Xposition => t.x = v,
                    Channel::Yposition => t.y = v,
                    Channel::Zposition => t.z = v,
                    Channel::Xrotation => local *= DMat3::from_rotation_x(v.to_radians()),
                    Channel::Yrotation => local *= DMat3::from_rotation_y(v.to_radians()),
                    Channel::Zrotation => local *= DMat3::from_rotation_z(v.to_radians()),
                }
            }
            match j.parent {
                None => {
                    rot.push(local);
                    pos.push(j.offset + t);
                }
                Some(p) => {
                    rot.push(rot[p] * local);
                    pos.push(pos[p] + rot[p] * j.offset);
                }
            }
        }
        (rot, pos)
    }
}

/// A parse error at line `line` of `path`.
fn line_error(path: &Path, line: usize, m: &str) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        message: format!("line {line}: {m}"),
    }
}

/// The HIERARCHY section as parsed.
struct Hierarchy {
    /// Joints, parents first.
    joints: Vec<BvhJoint>,
    /// Channels of all joints together (the values a frame has).
    channels_total: usize,
    /// The line of `MOTION` (errors about the motion section as a whole point here).
    last_line: usize,
}

/// The state of the HIERARCHY parser between lines.
struct HierarchyParser<'p> {
    /// The file, for errors.
    path: &'p Path,
    /// Joints so far.
    joints: Vec<BvhJoint>,
    /// Open blocks: a joint, or `None` for an end site.
    stack: Vec<Option<usize>>,
    /// Channels declared so far.
    channels_total: usize,
    /// A `ROOT`/`JOINT` line's (name, parent) waiting for its `{`.
    pending: Option<(String, Option<usize>)>,
    /// Inside an `End Site` block.
    in_end_site: bool,
    /// A `HIERARCHY` line was seen.
    seen_hierarchy: bool,
}

/// Reads lines up to and including `MOTION`: the joint tree with offsets and channels.
fn parse_hierarchy<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    path: &Path,
) -> Result<Hierarchy> {
    let mut h = HierarchyParser {
        path,
        joints: Vec::new(),
        stack: Vec::new(),
        channels_total: 0,
        pending: None,
        in_end_site: false,
        seen_hierarchy: false,
    };
    let mut last_line = 0;
    loop {
        let Some((ln, line)) = lines.next() else {
            return Err(line_error(path, last_line, "file ends before MOTION"));
        };
        last_line = ln;
        let mut tok = line.split_whitespace();
        match tok.next() {
            None => continue,
            Some("HIERARCHY") => h.seen_hierarchy = true,
            Some(kw @ ("ROOT" | "JOINT")) => h.joint_line(ln, kw, tok)?,
            Some("End") => {
                h.in_end_site = true;
            }
            Some("{") => h.open(ln)?,
            Some("}") => h.close(ln)?,
            Some("OFFSET") => h.offset(ln, tok)?,
            Some("CHANNELS") => h.channels(ln, tok)?,
            Some("MOTION") => break,
            Some(other) => return Err(line_error(path, ln, &format!("unexpected '{other}'"))),
        }
    }
    if h.joints.is_empty() {
        return Err(line_error(path, last_line, "no joints"));
    }
    Ok(Hierarchy {
        joints: h.joints,
        channels_total: h.channels_total,
        last_line,
    })
}

impl HierarchyParser<'_> {
    /// The error `m` at line `ln`.
    fn err(&self, ln: usize, m: &str) -> Error {
        line_error(self.path, ln, m)
    }

    /// `ROOT name` / `JOINT name` (`kw`, then the name's tokens `tok`): the joint waits for its
    /// `{`, its parent the innermost open joint.
    fn joint_line(&mut self, ln: usize, kw: &str, tok: std::str::SplitWhitespace) -> Result<()> {
        if !self.seen_hierarchy {
            return Err(self.err(ln, "no HIERARCHY header"));
        }
        let name = tok.collect::<Vec<_>>().join(" ");
        if name.is_empty() {
            return Err(self.err(ln, &format!("{kw} without a name")));
        }
        let parent = self.stack.last().copied().flatten();
        if kw == "ROOT" && !self.joints.is_empty() {
            return Err(self.err(ln, "more than one ROOT"));
        }
        self.pending = Some((name, parent));
        Ok(())
    }

    /// `{`: opens an end site's block, or the pending joint's (the joint is added).
    fn open(&mut self, ln: usize) -> Result<()> {
        if self.in_end_site {
            self.stack.push(None);
        } else {
            let Some((name, parent)) = self.pending.take() else {
                return Err(self.err(ln, "'{' without a joint"));
            };
            self.joints.push(BvhJoint {
                name,
                parent,
                offset: DVec3::ZERO,
                channels: Vec::new(),
                first: self.channels_total,
            });
            self.stack.push(Some(self.joints.len() - 1));
        }
        Ok(())
    }

    /// `}`: closes the innermost block.
    fn close(&mut self, ln: usize) -> Result<()> {
        if self.stack.pop().is_none() {
            return Err(self.err(ln, "unbalanced '}'"));
        }
        self.in_end_site = false;
        Ok(())
    }

    /// `OFFSET x y z` (`tok`): the innermost joint's rest offset (an end site's is checked and
    /// dropped).
    fn offset(&mut self, ln: usize, tok: std::str::SplitWhitespace) -> Result<()> {
        let v: Vec<f64> = tok
            .map(|t| t.parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| self.err(ln, "bad OFFSET number"))?;
        if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
            return Err(self.err(ln, "OFFSET needs 3 finite numbers"));
        }
        if !self.in_end_site {
            let j = self
                .stack
                .last()
                .copied()
                .flatten()
                .ok_or_else(|| self.err(ln, "OFFSET outside a joint"))?;
            self.joints[j].offset = DVec3::new(v[0], v[1], v[2]);
        }
        Ok(())
    }

    /// `CHANNELS n name…` (`tok`): the innermost joint's channels, numbered after those
    /// declared so far.
    fn channels(&mut self, ln: usize, mut tok: std::str::SplitWhitespace) -> Result<()> {
        let j = self
            .stack
            .last()
            .copied()
            .flatten()
            .ok_or_else(|| self.err(ln, "CHANNELS outside a joint"))?;
        let count: usize = tok
            .next()
            .and_then(|t| t.parse().ok())
            .ok_or_else(|| self.err(ln, "CHANNELS needs a count"))?;
        let chans: Vec<Channel> = tok
            .map(|t| match t {
                "Xposition" => Ok(Channel::Xposition),
                "Yposition" => Ok(Channel::Yposition),
                "Zposition" => Ok(Channel::Zposition),
                "Xrotation" => Ok(Channel::Xrotation),
                "Yrotation" => Ok(Channel::Yrotation),
                "Zrotation" => Ok(Channel::Zrotation),
                other => Err(self.err(ln, &format!("unknown channel '{other}'"))),
            })
            .collect::<Result<_>>()?;
        if chans.len() != count {
            return Err(self.err(ln, &format!("CHANNELS says {count}, lists {}", chans.len())));
        }
        self.joints[j].first = self.channels_total;
        self.channels_total += count;
        self.joints[j].channels = chans;
        Ok(())
    }
}

/// The MOTION section as parsed.
struct MotionSection {
    /// Frames × channel values.
    frames: Vec<Vec<f64>>,
    /// Seconds per frame.
    frame_time: f64,
}

/// Reads the lines after `MOTION`: `Frames:`, `Frame Time:` and the frames, each with
/// `hierarchy`'s channel count of finite values.
fn parse_motion<'a>(
    lines: impl Iterator<Item = (usize, &'a str)>,
    hierarchy: &Hierarchy,
    path: &Path,
) -> Result<MotionSection> {
    let err = |line: usize, m: &str| line_error(path, line, m);
    let last_line = hierarchy.last_line;
    let mut frames_n = None;
    let mut frame_time = None;
    let mut frames = Vec::new();
    for (ln, line) in lines {
        if line.is_empty() {
            continue;
        }
        if let Some(v) = line.strip_prefix("Frames:") {
            frames_n = Some(
                v.trim()
                    .parse::<usize>()
                    .map_err(|_| err(ln, "bad frame count"))?,
            );
        } else if let Some(v) = line.strip_prefix("Frame Time:") {
            frame_time = Some(
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| err(ln, "bad frame time"))?,
            );
        } else {
            frames.push(parse_frame(ln, line, hierarchy.channels_total, path)?);
        }
    }
    let n = frames_n.ok_or_else(|| err(last_line, "no 'Frames:' line"))?;
    if frames.len() != n {
        return Err(err(
            last_line,
            &format!("'Frames: {n}' but {} frames follow", frames.len()),
        ));
    }
    Ok(MotionSection {
        frames,
        frame_time: frame_time.ok_or_else(|| err(last_line, "no 'Frame Time:' line"))?,
    })
}

/// One frame's line (`ln`): exactly `channels_total` finite numbers.
fn parse_frame(ln: usize, line: &str, channels_total: usize, path: &Path) -> Result<Vec<f64>> {
    let vals: Vec<f64> = line
        .split_whitespace()
        .map(|t| t.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| line_error(path, ln, "bad number in a frame"))?;
    if vals.len() != channels_total || vals.iter().any(|x| !x.is_finite()) {
        return Err(line_error(
            path,
            ln,
            &format!(
                "frame has {} values, expected {channels_total} finite ones",
                vals.len()
            ),
        ));
    }
    Ok(vals)
}
