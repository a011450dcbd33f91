//! A hand-written SVG picture of a course (no plotting dependency): the path coloured by
//! terrain, start and end markers, direction arrows, vertex labels, a 10 m scale bar and a
//! legend.

use std::fmt::Write;

use crate::course::Course;
use crate::params::Terrain;

/// Fill colour of a terrain in the pictures.
pub fn terrain_colour(t: Terrain) -> &'static str {
    match t {
        Terrain::Concrete => "#7f7f7f",
        Terrain::Gravel => "#b5651d",
        Terrain::Sand => "#e3b341",
        Terrain::Grass => "#3a9d23",
        Terrain::Ice => "#4fb3e8",
    }
}

/// SVG text of `course` (deterministic: the same course gives the same bytes).
pub fn course_svg(course: &Course) -> String {
    let path = course.path();
    let v = path.vertices();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in v {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    let margin = 4.0;
    let (x0, x1, y0, y1) = (x0 - margin, x1 + margin, y0 - margin, y1 + margin);
    let scale = 640.0 / (x1 - x0).max(y1 - y0);
    let (w, h) = ((x1 - x0) * scale, (y1 - y0) * scale);
    let legend_h = 70.0;
    // World (x right, y up) to picture (x right, y down).
    let px = |x: f64| (x - x0) * scale;
    let py = |y: f64| (y1 - y) * scale;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="0 0 {:.0} {:.0}" font-family="sans-serif" font-size="12">"#,
        w,
        h + legend_h,
        w,
        h + legend_h
    );
    let _ = writeln!(
        s,
        r##"<rect x="0" y="0" width="{w:.0}" height="{:.0}" fill="#ffffff"/>"##,
        h + legend_h
    );
    // 5 m grid.
    let _ = writeln!(s, r##"<g stroke="#e6e6e6" stroke-width="1">"##);
    let mut gx = (x0 / 5.0).ceil() * 5.0;
    while gx <= x1 {
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" y1="0" x2="{:.1}" y2="{h:.1}"/>"#,
            px(gx),
            px(gx)
        );
        gx += 5.0;
    }
    let mut gy = (y0 / 5.0).ceil() * 5.0;
    while gy <= y1 {
        let _ = writeln!(
            s,
            r#"<line x1="0" y1="{:.1}" x2="{w:.1}" y2="{:.1}"/>"#,
            py(gy),
            py(gy)
        );
        gy += 5.0;
    }
    let _ = writeln!(s, "</g>");
    // Path, one polyline per run of equal terrain.
    let mut start = 0;
    while start + 1 < v.len() {
        let t = course.terrain_at(start);
        let mut end = start + 1;
        while end + 1 < v.len() && course.terrain_at(end) == t {
            end += 1;
        }
        let pts: Vec<String> = v[start..=end]
            .iter()
            .map(|p| format!("{:.1},{:.1}", px(p.x), py(p.y)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="5" stroke-linejoin="round" stroke-linecap="round"/>"#,
            pts.join(" "),
            terrain_colour(t)
        );
        start = end;
    }
    // Vertices as small dots.
    let _ = writeln!(s, r##"<g fill="#202020">"##);
    for p in v {
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{:.1}" r="0.8"/>"#,
            px(p.x),
            py(p.y)
        );
    }
    let _ = writeln!(s, "</g>");
    // Direction arrows every 15 m, a fixed size in pixels.
    let unit = 1.0 / scale;
    let mut d = 7.5;
    while d < path.length() {
        let pt = path.point(d);
        let (c, t, n) = (pt.position, pt.tangent, pt.normal);
        let tip = c + 9.0 * unit * t;
        let l = c - 5.0 * unit * t + 5.0 * unit * n;
        let r = c - 5.0 * unit * t - 5.0 * unit * n;
        let _ = writeln!(
            s,
            r##"<polygon points="{:.1},{:.1} {:.1},{:.1} {:.1},{:.1}" fill="#000000"/>"##,
            px(tip.x),
            py(tip.y),
            px(l.x),
            py(l.y),
            px(r.x),
            py(r.y)
        );
        d += 15.0;
    }
    // Vertex labels every 50 vertices, to the right of the path; labels of vertices at the
    // same place (a second lap) are merged ("0, 100, 200").
    let mut labels: Vec<(nalgebra::Vector2<f64>, String)> = Vec::new();
    for i in (0..v.len()).step_by(50) {
        let pt = path.point(path.arc_length_at(i));
        let q = pt.position - 18.0 * unit * pt.normal;
        match labels
            .iter_mut()
            .find(|(p, _)| (p - q).norm() < 10.0 * unit)
        {
            Some((_, text)) => {
                let _ = write!(text, ", {i}");
            }
            None => labels.push((q, i.to_string())),
        }
    }
    for (q, text) in &labels {
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#303030">{text}</text>"##,
            px(q.x),
            py(q.y) + 4.0
        );
    }
    // Start (green) and end (red).
    let (a, b) = (v[0], v[v.len() - 1]);
    let _ = writeln!(
        s,
        r##"<circle cx="{:.1}" cy="{:.1}" r="7" fill="none" stroke="#00a000" stroke-width="3"/>"##,
        px(a.x),
        py(a.y)
    );
    let _ = writeln!(
        s,
        r##"<rect x="{:.1}" y="{:.1}" width="10" height="10" fill="none" stroke="#d00000" stroke-width="2"/>"##,
        px(b.x) - 5.0,
        py(b.y) - 5.0
    );
    // Legend: title, terrains present, scale bar.
    let ly = h + 22.0;
    let _ = writeln!(
        s,
        r##"<text x="10" y="{ly:.1}" font-size="14" fill="#000000">{}: {:.1} m, {} vertices {:.2} m apart; start ○, end □</text>"##,
        course.name(),
        path.length(),
        v.len(),
        path.mean_spacing()
    );
    let mut lx = 10.0;
    for t in Terrain::ALL {
        if (0..v.len()).any(|i| course.terrain_at(i) == t) {
            let _ = writeln!(
                s,
                r#"<rect x="{lx:.1}" y="{:.1}" width="24" height="8" fill="{}"/>"#,
                ly + 16.0,
                terrain_colour(t)
            );
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}" fill="#000000">{}</text>"##,
                lx + 30.0,
                ly + 24.0,
                t.name()
            );
            lx += 100.0;
        }
    }
    let bar = 10.0 * scale;
    let bx = w - bar - 20.0;
    let _ = writeln!(
        s,
        r##"<line x1="{bx:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#000000" stroke-width="3"/>"##,
        ly + 20.0,
        bx + bar,
        ly + 20.0
    );
    let _ = writeln!(
        s,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#000000">10 m</text>"##,
        bx + bar / 2.0,
        ly + 36.0
    );
    s.push_str("</svg>\n");
    s
}
