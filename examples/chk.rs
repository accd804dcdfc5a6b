use facefuse::expression::Expression;
fn main() {
    let mut bad = 0;
    let tris = [[60usize, 48, 49], [64, 54, 53], [60, 48, 59], [64, 54, 55], [21, 22, 23], [21, 22, 20]];
    for i in 0..90 {
        let p = facefuse::synth::subject(facefuse::synth::BUILTIN_SEED, i);
        let n = p.landmarks(None);
        for e in Expression::ALL {
            let s = p.landmarks(Some((e, 1.0)));
            for t in tris {
                let area = |s: &facefuse::landmarks::Shape| (s.points[t[1]] - s.points[t[0]]).perp_dot(s.points[t[2]] - s.points[t[0]]);
                if area(&n) * area(&s) <= 0.0 { bad += 1; if bad < 10 { println!("{i} {e} {t:?}: neutral {} expr {}", area(&n), area(&s)); } }
            }
        }
    }
    println!("bad {bad}");
}
