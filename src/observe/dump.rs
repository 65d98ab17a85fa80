//! Particle dumps for visualisation tools: frames of grains as extended XYZ (read by OVITO and
//! ASE) and as legacy VTK polydata (read by ParaView and VisIt: one vertex per grain with its
//! radius, velocity, fixedness and height as point data; a Glyph filter scaled by `radius` draws
//! the spheres). `sandpile simulate` writes trajectories of such frames ([`crate::simulate`],
//! `docs/trajectories.md`): [`xyz_frame`] and [`vtk_frame`] add the time and the grain ids, and
//! [`vtk_series`] lists the VTK frames with their times for ParaView.
//!
//! Plain data in, text out; numbers are written in Rust's shortest round-trip form, so a dump holds
//! the simulation's exact values. 2D grains are written with z = 0 (and zero z velocity).
//!
//! Species: readers need a chemical symbol in the `species` column (ASE refuses anything else,
//! OVITO colours by it), so fixed grains (the 2D table, the 3D rim) are [`SPECIES_FIXED`] (`Si`)
//! and mobile grains [`SPECIES_MOBILE`] (`C`); the element means nothing physical (every radius is
//! in the `radius` column). The integer column `fixed` (1 fixed, 0 mobile) says the same thing in
//! numbers; it is not called `type` because OVITO reads a `type` column as the particle type too,
//! and two columns would compete for it.

/// The species written for fixed grains (table, rim): a chemical symbol, as ASE requires.
pub const SPECIES_FIXED: &str = "Si";
/// The species written for mobile grains.
pub const SPECIES_MOBILE: &str = "C";
/// The `Properties` of a frame without grain ids ([`extended_xyz`]).
pub const XYZ_PROPERTIES: &str = "species:S:1:pos:R:3:radius:R:1:velo:R:3:fixed:I:1";
/// The `Properties` of a frame with grain ids ([`xyz_frame`] with ids): [`XYZ_PROPERTIES`], then
/// `id` (OVITO's particle identifier: it follows a grain across frames whatever its line).
pub const XYZ_PROPERTIES_WITH_ID: &str = "species:S:1:pos:R:3:radius:R:1:velo:R:3:fixed:I:1:id:I:1";

/// One frame of grains, positions and velocities with three components (z = 0 in 2D).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleFrame {
    /// Centre positions [d].
    pub x: Vec<[f64; 3]>,
    /// Velocities [sqrt(g d)].
    pub v: Vec<[f64; 3]>,
    /// Radii [d].
    pub radius: Vec<f64>,
    /// Fixed grains (the 2D table, the 3D rim), written as species [`SPECIES_FIXED`] with
    /// `fixed` = 1; mobile ones as [`SPECIES_MOBILE`] with `fixed` = 0.
    pub fixed: Vec<bool>,
    /// The cell the frame is drawn in: its lower corner [d].
    pub origin: [f64; 3],
    /// The cell's edge lengths along x, y, z [d] (non-periodic).
    pub lengths: [f64; 3],
}

impl ParticleFrame {
    /// Number of grains.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the frame has no grain.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// True when the frame is a 2D one: every z and every z velocity is exactly 0 (how 2D
    /// grains are written). A 3D pile never has that (its grains rest above the table's plane).
    pub fn is_planar(&self) -> bool {
        self.x.iter().all(|p| p[2] == 0.0) && self.v.iter().all(|v| v[2] == 0.0)
    }

    fn check(&self) -> Result<(), String> {
        let n = self.x.len();
        if self.v.len() != n || self.radius.len() != n || self.fixed.len() != n {
            return Err(format!(
                "particle frame: {} positions but {} velocities, {} radii, {} fixed flags",
                n,
                self.v.len(),
                self.radius.len(),
                self.fixed.len()
            ));
        }
        Ok(())
    }
}

/// The vertical axis of a frame: the one the VTK `height` array holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Up {
    /// y is up (2D scenes).
    Y,
    /// z is up (3D scenes).
    Z,
}

impl Up {
    /// The vertical axis of a scene of dimension `dim` (2: y, else z).
    pub fn of_dim(dim: usize) -> Self {
        if dim == 2 {
            Up::Y
        } else {
            Up::Z
        }
    }

    fn index(self) -> usize {
        match self {
            Up::Y => 1,
            Up::Z => 2,
        }
    }
}

fn check_ids(frame: &ParticleFrame, ids: Option<&[u32]>) -> Result<(), String> {
    match ids {
        Some(ids) if ids.len() != frame.len() => Err(format!(
            "particle frame: {} positions but {} ids",
            frame.len(),
            ids.len()
        )),
        _ => Ok(()),
    }
}

/// The frame as extended XYZ: a count line, a comment line with `Lattice` (the cell's edge
/// vectors), `Origin`, `Properties=`[`XYZ_PROPERTIES`] and `pbc="F F F"`, then one line per
/// grain: species ([`SPECIES_FIXED`] or [`SPECIES_MOBILE`]), x y z, radius, vx vy vz, fixed (1
/// or 0). A single frame without a time or ids: see [`xyz_frame`] for trajectory frames.
pub fn extended_xyz(frame: &ParticleFrame) -> Result<String, String> {
    xyz_frame(frame, None, None)
}

/// One extended XYZ frame, as [`extended_xyz`], with `Time=<time>` [sqrt(d/g)] on the comment
/// line if `time` is given (always written with a decimal point or an exponent, so readers take
/// it as a real number) and an `id` column (`Properties=`[`XYZ_PROPERTIES_WITH_ID`]) if `ids` is
/// given. Frames of a trajectory are these, one after another in one file.
pub fn xyz_frame(
    frame: &ParticleFrame,
    time: Option<f64>,
    ids: Option<&[u32]>,
) -> Result<String, String> {
    frame.check()?;
    check_ids(frame, ids)?;
    let [lx, ly, lz] = frame.lengths;
    let [ox, oy, oz] = frame.origin;
    let properties = if ids.is_some() {
        XYZ_PROPERTIES_WITH_ID
    } else {
        XYZ_PROPERTIES
    };
    let time = match time {
        Some(t) => format!(" Time={t:?}"),
        None => String::new(),
    };
    let mut s = format!(
        "{}\nLattice=\"{lx} 0 0 0 {ly} 0 0 0 {lz}\" Origin=\"{ox} {oy} {oz}\" \
         Properties={properties}{time} pbc=\"F F F\"\n",
        frame.len()
    );
    for i in 0..frame.len() {
        let (species, fixed) = if frame.fixed[i] {
            (SPECIES_FIXED, 1)
        } else {
            (SPECIES_MOBILE, 0)
        };
        let ([x, y, z], [vx, vy, vz]) = (frame.x[i], frame.v[i]);
        s.push_str(&format!(
            "{species} {x} {y} {z} {} {vx} {vy} {vz} {fixed}",
            frame.radius[i]
        ));
        if let Some(ids) = ids {
            s.push_str(&format!(" {}", ids[i]));
        }
        s.push('\n');
    }
    Ok(s)
}

/// The frame as a legacy ASCII VTK file (`DATASET POLYDATA`): the centres as points, one vertex
/// cell per grain, and point data `radius` [d], `fixed` (1 or 0), `height` [d] and the vector
/// `velocity` [sqrt(g d)]. `title` goes into the header line (newlines replaced). `height` is the
/// vertical coordinate: y for a 2D frame ([`ParticleFrame::is_planar`]), else z.
pub fn vtk_polydata(frame: &ParticleFrame, title: &str) -> Result<String, String> {
    let up = if frame.is_planar() { Up::Y } else { Up::Z };
    vtk_frame(frame, title, up, None, None)
}

/// One legacy VTK frame, as [`vtk_polydata`] with the vertical axis `up` given, plus, if `time`
/// is given, a field-data array `TIME` [sqrt(d/g)] (the dataset's time for VisIt; ParaView takes
/// the times from [`vtk_series`]) and, if `ids` is given, a point-data array `id` (the grain's
/// id, which follows it across frames).
pub fn vtk_frame(
    frame: &ParticleFrame,
    title: &str,
    up: Up,
    time: Option<f64>,
    ids: Option<&[u32]>,
) -> Result<String, String> {
    frame.check()?;
    check_ids(frame, ids)?;
    let n = frame.len();
    let mut s = format!(
        "# vtk DataFile Version 3.0\n{}\nASCII\nDATASET POLYDATA\n",
        title.replace(['\n', '\r'], " ")
    );
    if let Some(t) = time {
        s.push_str(&format!("FIELD FieldData 1\nTIME 1 1 double\n{t:?}\n"));
    }
    s.push_str(&format!("POINTS {n} double\n"));
    for [x, y, z] in &frame.x {
        s.push_str(&format!("{x} {y} {z}\n"));
    }
    s.push_str(&format!("VERTICES {n} {}\n", 2 * n));
    for i in 0..n {
        s.push_str(&format!("1 {i}\n"));
    }
    s.push_str(&format!(
        "POINT_DATA {n}\nSCALARS radius double 1\nLOOKUP_TABLE default\n"
    ));
    for r in &frame.radius {
        s.push_str(&format!("{r}\n"));
    }
    s.push_str("SCALARS fixed int 1\nLOOKUP_TABLE default\n");
    for f in &frame.fixed {
        s.push_str(if *f { "1\n" } else { "0\n" });
    }
    s.push_str("SCALARS height double 1\nLOOKUP_TABLE default\n");
    let k = up.index();
    for p in &frame.x {
        s.push_str(&format!("{}\n", p[k]));
    }
    if let Some(ids) = ids {
        s.push_str("SCALARS id int 1\nLOOKUP_TABLE default\n");
        for id in ids {
            s.push_str(&format!("{id}\n"));
        }
    }
    s.push_str("VECTORS velocity double\n");
    for [vx, vy, vz] in &frame.v {
        s.push_str(&format!("{vx} {vy} {vz}\n"));
    }
    Ok(s)
}

/// A ParaView file-series index (`<name>.vtk.series`, JSON): the VTK frames `files` (names
/// relative to the index's folder) with their times [sqrt(d/g)], so that ParaView animates them
/// in simulated time rather than by frame number.
pub fn vtk_series(files: &[(String, f64)]) -> String {
    let list: Vec<serde_json::Value> = files
        .iter()
        .map(|(name, time)| serde_json::json!({ "name": name, "time": time }))
        .collect();
    let doc = serde_json::json!({ "file-series-version": "1.0", "files": list });
    let mut s = serde_json::to_string_pretty(&doc).expect("a series index always serialises");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> ParticleFrame {
        ParticleFrame {
            x: vec![[0.0, 0.5, 0.0], [1.25, -3.0, 2.5]],
            v: vec![[0.0, 0.0, 0.0], [0.1, -0.2, 3.0]],
            radius: vec![0.5, 0.45],
            fixed: vec![true, false],
            origin: [-2.0, -4.0, -1.0],
            lengths: [6.0, 8.0, 5.0],
        }
    }

    /// A 2D frame: z = 0 and zero z velocity throughout.
    fn frame_2d() -> ParticleFrame {
        ParticleFrame {
            x: vec![[-1.0, 0.5, 0.0], [0.25, 3.75, 0.0]],
            v: vec![[0.0, 0.0, 0.0], [0.5, -1.5, 0.0]],
            radius: vec![0.5, 0.4],
            fixed: vec![true, false],
            origin: [-3.0, -1.0, -0.5],
            lengths: [6.0, 6.0, 1.0],
        }
    }

    /// The XYZ header counts the grains and declares the columns each line holds; values are
    /// exact; the species are chemical symbols.
    #[test]
    fn xyz_lines() {
        let s = extended_xyz(&frame()).unwrap();
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "2");
        assert!(lines[1].starts_with("Lattice=\"6 0 0 0 8 0 0 0 5\" Origin=\"-2 -4 -1\""));
        assert!(lines[1].contains(&format!("Properties={XYZ_PROPERTIES} ")));
        assert!(!lines[1].contains("Time="));
        assert_eq!(lines[2], "Si 0 0.5 0 0.5 0 0 0 1");
        assert_eq!(lines[3], "C 1.25 -3 2.5 0.45 0.1 -0.2 3 0");
        assert_eq!(lines.len(), 4);
    }

    /// A trajectory frame carries its time (as a real number) and the grain ids.
    #[test]
    fn xyz_frame_with_time_and_ids() {
        let s = xyz_frame(&frame(), Some(2.0), Some(&[7, 42])).unwrap();
        let lines: Vec<&str> = s.lines().collect();
        assert!(lines[1].contains(&format!("Properties={XYZ_PROPERTIES_WITH_ID} Time=2.0 ")));
        assert_eq!(lines[2], "Si 0 0.5 0 0.5 0 0 0 1 7");
        assert_eq!(lines[3], "C 1.25 -3 2.5 0.45 0.1 -0.2 3 0 42");
        assert!(xyz_frame(&frame(), Some(1.0), Some(&[1]))
            .unwrap_err()
            .contains("ids"));
        let columns: usize = XYZ_PROPERTIES_WITH_ID
            .split(':')
            .skip(2)
            .step_by(3)
            .map(|c| c.parse::<usize>().unwrap())
            .sum();
        assert_eq!(lines[2].split(' ').count(), columns);
    }

    /// The VTK file's sections have the sizes their headers announce, and every number parses
    /// back to the value written.
    #[test]
    fn vtk_sections() {
        let s = vtk_polydata(&frame(), "two\ngrains").unwrap();
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "# vtk DataFile Version 3.0");
        assert_eq!(lines[1], "two grains");
        let at = |h: &str| lines.iter().position(|l| l.starts_with(h)).unwrap();
        assert_eq!(lines[at("POINTS")], "POINTS 2 double");
        assert_eq!(lines[at("POINTS") + 2], "1.25 -3 2.5");
        assert_eq!(lines[at("VERTICES")], "VERTICES 2 4");
        assert_eq!(lines[at("VERTICES") + 2], "1 1");
        assert_eq!(lines[at("SCALARS fixed") + 2], "1");
        assert_eq!(lines[at("SCALARS height") + 3], "2.5");
        let v: Vec<f64> = lines[at("VECTORS") + 2]
            .split(' ')
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(v, vec![0.1, -0.2, 3.0]);
        assert_eq!(lines.len(), at("VECTORS") + 3);
        let mut bad = frame();
        bad.radius.pop();
        assert!(vtk_polydata(&bad, "").unwrap_err().contains("radii"));
    }

    /// In 2D the height is y (the vertical axis), not the z = 0 of the plane.
    #[test]
    fn vtk_height_is_y_in_2d() {
        assert!(frame_2d().is_planar() && !frame().is_planar());
        let s = vtk_polydata(&frame_2d(), "2d").unwrap();
        let lines: Vec<&str> = s.lines().collect();
        let at = |h: &str| lines.iter().position(|l| l.starts_with(h)).unwrap();
        assert_eq!(lines[at("SCALARS height") + 2], "0.5");
        assert_eq!(lines[at("SCALARS height") + 3], "3.75");
        assert_eq!(s, vtk_frame(&frame_2d(), "2d", Up::Y, None, None).unwrap());
    }

    /// A trajectory frame's VTK file has its time as field data and the ids as point data.
    #[test]
    fn vtk_frame_with_time_and_ids() {
        let s = vtk_frame(&frame_2d(), "t", Up::of_dim(2), Some(1.5), Some(&[3, 9])).unwrap();
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(
            &lines[3..7],
            &[
                "DATASET POLYDATA",
                "FIELD FieldData 1",
                "TIME 1 1 double",
                "1.5"
            ]
        );
        let at = |h: &str| lines.iter().position(|l| l.starts_with(h)).unwrap();
        assert_eq!(lines[at("SCALARS id") + 2], "3");
        assert_eq!(lines[at("SCALARS id") + 3], "9");
        assert_eq!(lines[at("SCALARS height") + 3], "3.75");
        let series: serde_json::Value =
            serde_json::from_str(&vtk_series(&[("frame-000001.vtk".into(), 1.5)])).unwrap();
        assert_eq!(series["files"][0]["name"], "frame-000001.vtk");
        assert_eq!(series["files"][0]["time"], 1.5);
    }
}
