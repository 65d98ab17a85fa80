//! Particle dumps for visualisation tools: one frame of grains as extended XYZ (read by OVITO, ASE)
//! and as legacy VTK polydata (read by ParaView and VisIt: one vertex per grain with its radius,
//! velocity, fixedness and height as point data; a Glyph filter scaled by `radius` draws the
//! spheres).
//!
//! Plain data in, text out; numbers are written in Rust's shortest round-trip form, so a dump holds
//! the simulation's exact values. 2D grains are written with z = 0 (and zero z velocity).

/// One frame of grains, positions and velocities with three components (z = 0 in 2D).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleFrame {
    /// Centre positions [d].
    pub x: Vec<[f64; 3]>,
    /// Velocities [sqrt(g d)].
    pub v: Vec<[f64; 3]>,
    /// Radii [d].
    pub radius: Vec<f64>,
    /// Fixed grains (the 2D table, the 3D rim), written as species `T`; mobile ones as `G`.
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

/// The frame as extended XYZ: a count line, a comment line with `Lattice` (the cell's edge
/// vectors), `Origin`, `Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3` and `pbc="F F F"`,
/// then one line per grain: species (`T` fixed, `G` mobile), x y z, radius, vx vy vz.
pub fn extended_xyz(frame: &ParticleFrame) -> Result<String, String> {
    frame.check()?;
    let [lx, ly, lz] = frame.lengths;
    let [ox, oy, oz] = frame.origin;
    let mut s = format!(
        "{}\nLattice=\"{lx} 0 0 0 {ly} 0 0 0 {lz}\" Origin=\"{ox} {oy} {oz}\" Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3 pbc=\"F F F\"\n",
        frame.len()
    );
    for i in 0..frame.len() {
        let species = if frame.fixed[i] { "T" } else { "G" };
        let ([x, y, z], [vx, vy, vz]) = (frame.x[i], frame.v[i]);
        s.push_str(&format!(
            "{species} {x} {y} {z} {} {vx} {vy} {vz}\n",
            frame.radius[i]
        ));
    }
    Ok(s)
}

/// The frame as a legacy ASCII VTK file (`DATASET POLYDATA`): the centres as points, one vertex
/// cell per grain, and point data `radius` [d], `fixed` (1 or 0), `height` (z [d]) and the
/// vector `velocity` [sqrt(g d)]. `title` goes into the header line (newlines replaced).
pub fn vtk_polydata(frame: &ParticleFrame, title: &str) -> Result<String, String> {
    frame.check()?;
    let n = frame.len();
    let mut s = format!(
        "# vtk DataFile Version 3.0\n{}\nASCII\nDATASET POLYDATA\nPOINTS {n} double\n",
        title.replace(['\n', '\r'], " ")
    );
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
    for p in &frame.x {
        s.push_str(&format!("{}\n", p[2]));
    }
    s.push_str("VECTORS velocity double\n");
    for [vx, vy, vz] in &frame.v {
        s.push_str(&format!("{vx} {vy} {vz}\n"));
    }
    Ok(s)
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

    /// The XYZ header counts the grains and declares the columns each line holds; values are
    /// exact.
    #[test]
    fn xyz_lines() {
        let s = extended_xyz(&frame()).unwrap();
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines[0], "2");
        assert!(lines[1].starts_with("Lattice=\"6 0 0 0 8 0 0 0 5\" Origin=\"-2 -4 -1\""));
        assert!(lines[1].contains("Properties=species:S:1:pos:R:3:radius:R:1:velo:R:3"));
        assert_eq!(lines[2], "T 0 0.5 0 0.5 0 0 0");
        assert_eq!(lines[3], "G 1.25 -3 2.5 0.45 0.1 -0.2 3");
        assert_eq!(lines.len(), 4);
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
}
