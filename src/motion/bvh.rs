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
        let err = |line: usize, m: &str| Error::Parse {
            path: path.to_path_buf(),
            message: format!("line {line}: {m}"),
        };
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
        let mut joints: Vec<BvhJoint> = Vec::new();
        let mut stack: Vec<Option<usize>> = Vec::new();
        let mut channels_total = 0usize;
        let mut pending: Option<(String, Option<usize>)> = None;
        let mut in_end_site = false;
        let mut seen_hierarchy = false;
        let mut last_line = 0;
        loop {
            let Some((ln, line)) = lines.next() else {
                return Err(err(last_line, "file ends before MOTION"));
            };
            last_line = ln;
            let mut tok = line.split_whitespace();
            match tok.next() {
                None => continue,
                Some("HIERARCHY") => seen_hierarchy = true,
                Some(kw @ ("ROOT" | "JOINT")) => {
                    if !seen_hierarchy {
                        return Err(err(ln, "no HIERARCHY header"));
                    }
                    let name = tok.collect::<Vec<_>>().join(" ");
                    if name.is_empty() {
                        return Err(err(ln, &format!("{kw} without a name")));
                    }
                    let parent = stack.last().copied().flatten();
                    if kw == "ROOT" && !joints.is_empty() {
                        return Err(err(ln, "more than one ROOT"));
                    }
                    pending = Some((name, parent));
                }
                Some("End") => {
                    in_end_site = true;
                }
                Some("{") => {
                    if in_end_site {
                        stack.push(None);
                    } else {
                        let Some((name, parent)) = pending.take() else {
                            return Err(err(ln, "'{' without a joint"));
                        };
                        joints.push(BvhJoint {
                            name,
                            parent,
                            offset: DVec3::ZERO,
                            channels: Vec::new(),
                            first: channels_total,
                        });
                        stack.push(Some(joints.len() - 1));
                    }
                }
                Some("}") => {
                    if stack.pop().is_none() {
                        return Err(err(ln, "unbalanced '}'"));
                    }
                    in_end_site = false;
                }
                Some("OFFSET") => {
                    let v: Vec<f64> = tok
                        .map(|t| t.parse::<f64>())
                        .collect::<std::result::Result<_, _>>()
                        .map_err(|_| err(ln, "bad OFFSET number"))?;
                    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
                        return Err(err(ln, "OFFSET needs 3 finite numbers"));
                    }
                    if !in_end_site {
                        let j = stack
                            .last()
                            .copied()
                            .flatten()
                            .ok_or_else(|| err(ln, "OFFSET outside a joint"))?;
                        joints[j].offset = DVec3::new(v[0], v[1], v[2]);
                    }
                }
                Some("CHANNELS") => {
                    let j = stack
                        .last()
                        .copied()
                        .flatten()
                        .ok_or_else(|| err(ln, "CHANNELS outside a joint"))?;
                    let count: usize = tok
                        .next()
                        .and_then(|t| t.parse().ok())
                        .ok_or_else(|| err(ln, "CHANNELS needs a count"))?;
                    let chans: Vec<Channel> = tok
                        .map(|t| match t {
                            "Xposition" => Ok(Channel::Xposition),
                            "Yposition" => Ok(Channel::Yposition),
                            "Zposition" => Ok(Channel::Zposition),
                            "Xrotation" => Ok(Channel::Xrotation),
                            "Yrotation" => Ok(Channel::Yrotation),
                            "Zrotation" => Ok(Channel::Zrotation),
                            other => Err(err(ln, &format!("unknown channel '{other}'"))),
                        })
                        .collect::<Result<_>>()?;
                    if chans.len() != count {
                        return Err(err(
                            ln,
                            &format!("CHANNELS says {count}, lists {}", chans.len()),
                        ));
                    }
                    joints[j].first = channels_total;
                    channels_total += count;
                    joints[j].channels = chans;
                }
                Some("MOTION") => break,
                Some(other) => return Err(err(ln, &format!("unexpected '{other}'"))),
            }
        }
        if joints.is_empty() {
            return Err(err(last_line, "no joints"));
        }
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
                let vals: Vec<f64> = line
                    .split_whitespace()
                    .map(|t| t.parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|_| err(ln, "bad number in a frame"))?;
                if vals.len() != channels_total || vals.iter().any(|x| !x.is_finite()) {
                    return Err(err(
                        ln,
                        &format!(
                            "frame has {} values, expected {channels_total} finite ones",
                            vals.len()
                        ),
                    ));
                }
                frames.push(vals);
            }
        }
        let n = frames_n.ok_or_else(|| err(last_line, "no 'Frames:' line"))?;
        if frames.len() != n {
            return Err(err(
                last_line,
                &format!("'Frames: {n}' but {} frames follow", frames.len()),
            ));
        }
        Ok(Bvh {
            joints,
            frames,
            frame_time: frame_time.ok_or_else(|| err(last_line, "no 'Frame Time:' line"))?,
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
