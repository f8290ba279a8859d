//! Figure rendering: a six-panel figure (sensitivity-sized), SVG and PNG together.

use criterion::{criterion_group, criterion_main, Criterion};
use exocal::plot::{palette, save_figure, Figure, LineStyle, Panel, Series};

fn six_panels(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let panels: Vec<Panel> = (0..6)
        .map(|k| {
            let mut p = Panel::new(format!("link {k}"), "Perturbation (%)", "Fingertip deviation (mm)");
            for s in 0..4 {
                let pts =
                    (0..=10).map(|i| (-10.0 + 2.0 * i as f64, (s + k) as f64 * (i as f64 - 5.0).powi(2))).collect();
                let style = if s % 2 == 0 { LineStyle::LineAndMarkers } else { LineStyle::Dashed };
                p.series.push(Series::line(format!("series {s}"), pts, palette(s)).style(style));
            }
            let traj = (0..500).map(|i| (i as f64 / 50.0, (i as f64 / 40.0 + k as f64).sin())).collect();
            p.series.push(Series::line("trajectory", traj, palette(5)));
            p
        })
        .collect();
    let fig = Figure::new("Sensitivity", panels, 2);
    let stem = dir.path().join("six");
    c.bench_function("six_panel_figure_svg_png", |b| b.iter(|| save_figure(&fig, &stem).unwrap()));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = six_panels
}
criterion_main!(benches);
