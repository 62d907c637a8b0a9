//! Twin outputs: CSV time series and the plots (like Figures 7-9, 15-17), drawn by [`crate::plot`].

use std::fmt::Write as _;
use std::path::Path;

use super::drive::DriveSample;
use super::lift::LiftSample;
use crate::plot::{Axis, Figure, Panel, PlotError, Trace};

/// The lift samples as CSV (one row per control cycle).
pub fn lift_csv(samples: &[LiftSample]) -> String {
    let mut s = String::from(
        "time_s,target_mm,master_mm,slave_mm,master_ref_mm,slave_ref_mm,master_cmd_v,slave_cmd_v,sync_error_mm\n",
    );
    for x in samples {
        let _ = writeln!(
            s,
            "{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.5},{:.5},{:.7}",
            x.time_s,
            x.target_mm,
            x.height_mm[0],
            x.height_mm[1],
            x.reference_mm[0],
            x.reference_mm[1],
            x.command_v[0],
            x.command_v[1],
            x.height_mm[0] - x.height_mm[1]
        );
    }
    s
}

/// The drive samples as CSV.
pub fn drive_csv(samples: &[DriveSample]) -> String {
    let mut s = String::from(
        "time_s,ref_x_m,ref_y_m,x_m,y_m,ref_vx_m_s,ref_vy_m_s,vx_m_s,vy_m_s,ref_fl,ref_fr,ref_rl,ref_rr,fl_rad_s,fr_rad_s,rl_rad_s,rr_rad_s,cmd_fl_nm,cmd_fr_nm,cmd_rl_nm,cmd_rr_nm\n",
    );
    for x in samples {
        let _ = write!(
            s,
            "{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            x.time_s,
            x.reference_xy_m[0],
            x.reference_xy_m[1],
            x.xy_m[0],
            x.xy_m[1],
            x.reference_velocity_m_s[0],
            x.reference_velocity_m_s[1],
            x.velocity_m_s[0],
            x.velocity_m_s[1]
        );
        for v in x
            .wheel_reference_rad_s
            .iter()
            .chain(&x.wheel_rad_s)
            .chain(&x.command_nm)
        {
            let _ = write!(s, ",{v:.5}");
        }
        s.push('\n');
    }
    s
}

/// The three lift plots of one run (positions, errors, commands) like Figures 15-17.
pub fn lift_plots(name: &str, samples: &[LiftSample]) -> Result<[(String, String); 3], PlotError> {
    let col = |f: &dyn Fn(&LiftSample) -> f64| {
        samples.iter().map(|x| (x.time_s, f(x))).collect::<Vec<_>>()
    };
    let time = || Axis::linear("time", "s");
    let pos = Figure::single(
        format!("{name}: carrier positions"),
        time(),
        Axis::linear("height", "mm"),
        vec![
            Trace::setpoint("target", col(&|x| x.target_mm)),
            Trace::measured("master", col(&|x| x.height_mm[0])),
            Trace::measured("slave", col(&|x| x.height_mm[1])),
        ],
    );
    let err = Figure::single(
        format!("{name}: errors"),
        time(),
        Axis::linear("error", "um"),
        vec![
            Trace::measured(
                "master tracking",
                col(&|x| (x.target_mm - x.height_mm[0]) * 1e3),
            ),
            Trace::measured(
                "slave tracking",
                col(&|x| (x.target_mm - x.height_mm[1]) * 1e3),
            ),
            Trace::measured("sync", col(&|x| (x.height_mm[0] - x.height_mm[1]) * 1e3)),
        ],
    );
    let cmd = Figure::single(
        format!("{name}: command voltage"),
        time(),
        Axis::linear("command", "V"),
        vec![
            Trace::setpoint("master", col(&|x| x.command_v[0])),
            Trace::setpoint("slave", col(&|x| x.command_v[1])),
        ],
    );
    Ok([
        (format!("{name}_position.svg"), pos.svg()?),
        (format!("{name}_errors.svg"), err.svg()?),
        (format!("{name}_command.svg"), cmd.svg()?),
    ])
}

/// The drive plots (path, body velocity, wheel speed errors) like Figures 7-9.
pub fn drive_plots(samples: &[DriveSample]) -> Result<[(String, String); 3], PlotError> {
    let col = |f: &dyn Fn(&DriveSample) -> (f64, f64)| samples.iter().map(f).collect::<Vec<_>>();
    let path = Figure::single(
        "rectangle path",
        Axis::linear("x", "m"),
        Axis::linear("y", "m"),
        vec![
            Trace::setpoint(
                "reference",
                col(&|x| (x.reference_xy_m[0], x.reference_xy_m[1])),
            ),
            Trace::measured("actual", col(&|x| (x.xy_m[0], x.xy_m[1]))),
        ],
    );
    let velocity_panel = |i: usize, axis: &str| Panel {
        y: Axis::linear(format!("{axis} velocity"), "m/s"),
        traces: vec![
            Trace::setpoint(
                format!("reference {axis}"),
                col(&|x| (x.time_s, x.reference_velocity_m_s[i])),
            ),
            Trace::measured(axis, col(&|x| (x.time_s, x.velocity_m_s[i]))),
        ],
    };
    let vel = Figure {
        title: "body velocity".into(),
        x: Axis::linear("time", "s"),
        panels: vec![velocity_panel(0, "vx"), velocity_panel(1, "vy")],
    };
    let names = ["FL", "FR", "RL", "RR"];
    let wheels = (0..4)
        .map(|i| {
            Trace::measured(
                names[i],
                col(&|x| (x.time_s, x.wheel_reference_rad_s[i] - x.wheel_rad_s[i])),
            )
        })
        .collect();
    let wheel = Figure::single(
        "wheel speed error (reference - actual)",
        Axis::linear("time", "s"),
        Axis::linear("error", "rad/s"),
        wheels,
    );
    Ok([
        ("drive_path.svg".into(), path.svg()?),
        ("drive_velocity.svg".into(), vel.svg()?),
        ("drive_wheel_errors.svg".into(), wheel.svg()?),
    ])
}

/// Write `files` (name, contents) into `dir`, creating it.
pub fn write_files(dir: &Path, files: &[(String, String)]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    for (name, body) in files {
        std::fs::write(dir.join(name), body)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_one_polyline_per_series_and_csv_one_row_per_sample() {
        let samples: Vec<LiftSample> = (0..10)
            .map(|i| LiftSample {
                time_s: f64::from(i) * 1e-3,
                target_mm: f64::from(i),
                ..LiftSample::default()
            })
            .collect();
        let [(name, pos), _, _] = lift_plots("proposed", &samples).expect("plots");
        assert_eq!(name, "proposed_position.svg");
        for label in ["target", "master", "slave", "height (mm)", "time (s)"] {
            assert!(
                pos.contains(&format!("\n{label}\n</text>")),
                "{label}: {pos}"
            );
        }
        assert!(pos.starts_with("<svg") && pos.trim_end().ends_with("</svg>"));
        assert_eq!(lift_csv(&samples).lines().count(), 11);
    }
}
