//! The library's enums as command-line values: one table per type (spelling, variant, help), no
//! mirror enum and no `match` converting it. `Choice<T>` wraps a library value; clap parses it
//! through [`clap::ValueEnum`], the commands read `.0`.

use lrfcal::calib::{CenterMode, CostKind, LaserMode};
use lrfcal::camera::ModelKind;
use lrfcal::detect::SpotColor;
use lrfcal::lrf::io::Unit;
use lrfcal::lrf::problem::NoiseModel;
use lrfcal::settings::ScannerModel;
use lrfcal::sim::Scenario;
use lrfcal::study::robust::RobustRig;
use lrfcal::study::PoseSet;

/// A library enum value given on the command line.
#[derive(Clone, Copy, Debug)]
pub struct Choice<T>(pub T);

/// `impl ValueEnum for Choice<TYPE>` from a table `"spelling" => TYPE::Variant ("help")`.
macro_rules! choices {
    ($ty:ty { $($val:literal => $variant:path $(: $help:literal)?),+ $(,)? }) => {
        impl clap::ValueEnum for Choice<$ty> {
            fn value_variants<'a>() -> &'a [Self] {
                &[$(Choice($variant)),+]
            }
            fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
                #[allow(unreachable_patterns)]
                Some(match self.0 {
                    $($variant => clap::builder::PossibleValue::new($val)$(.help($help))?,)+
                    _ => return None,
                })
            }
        }
    };
}

choices!(ModelKind {
    "division" => ModelKind::Division,
    "brown" => ModelKind::Brown,
});

choices!(CostKind {
    "ml" => CostKind::Ml: "maximum likelihood",
    "paper" => CostKind::Paper: "the paper's eq. 33 (gamma-weighted spot)",
});

choices!(CenterMode {
    "free" => CenterMode::Free: "distortion centre estimated (the paper's model)",
    "tied" => CenterMode::Tied: "distortion centre tied to the principal point",
});

choices!(LaserMode {
    "auto" => LaserMode::Auto,
    "visible" => LaserMode::Visible,
    "invisible" => LaserMode::Invisible,
});

choices!(SpotColor {
    "red" => SpotColor::Red,
    "green" => SpotColor::Green,
    "ir" => SpotColor::Ir,
    "auto" => SpotColor::Auto,
});

choices!(Scenario {
    "table2" => Scenario::Table2: "the paper's Table 2 rig",
    "wide-angle" => Scenario::WideAngle: "a 640x480 wide-angle barrel lens (l1 < 0), 8x6 board of 38.7 mm",
    "tilted-beam" => Scenario::TiltedBeam: "the Table 2 camera with a beam tilted 5 degrees off the optical axis",
});

choices!(PoseSet {
    "default" => PoseSet::Default: "the scenario's pose distribution (Table 2: spot at 250-650 mm, tilt <= 45 deg)",
    "tilted" => PoseSet::Tilted: "tilt up to 70 deg",
    "near" => PoseSet::Near: "ranges scaled by 0.6 (Table 2: 150-390 mm)",
    "near-tilted" => PoseSet::NearTilted: "both",
    "deep" => PoseSet::Deep: "ranges from 0.6x the nearest to 2.3x the farthest (Table 2: 150-1500 mm)",
});

choices!(RobustRig {
    "table2" => RobustRig::Table2: "paper Table 2, visible beam, 0.5 px, 1 mm",
    "table4" => RobustRig::Table4: "the paper's real system (Table 4) simulated: 1280x1024, f 1055, 0.3-1.5 m",
    "wide" => RobustRig::Wide: "640x480 wide-angle (f 330), invisible beam, 0.5-2.7 m, 1 mm",
    "altimeter" => RobustRig::Altimeter: "wide-angle, invisible beam, 0.3-4.5 m, 15 mm noise, 1 cm quantisation",
});

choices!(ScannerModel {
    "vlp16" => ScannerModel::Vlp16: "Velodyne VLP-16 (16 rings 2 deg apart, 0.2 deg azimuth)",
    "os1-64" => ScannerModel::Os164: "Ouster OS1-64 (64 rings over +-16.6 deg, 1024 columns)",
    "line360" => ScannerModel::Line360: "360-degree 2-D scanner, 0.7 deg steps",
});

choices!(Unit {
    "mm" => Unit::Mm,
    "m" => Unit::M,
});

choices!(NoiseModel {
    "range" => NoiseModel::Range: "noise along the ray (the simulator's model: maximum likelihood)",
    "isotropic" => NoiseModel::Isotropic: "plain point-to-plane distances, equal weights",
});

/// `--lrf`: the kind of laser. Not a library type: `1d` is the single beam of [`lrfcal::calib`],
/// `2d` / `3d` the scanners of [`lrfcal::lrf::LrfKind`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Lrf {
    /// A single beam (ranges.csv, optionally a visible spot).
    #[value(name = "1d")]
    OneD,
    /// A 2-D line scanner (scans/NAME.csv|xyz with z = 0).
    #[value(name = "2d")]
    TwoD,
    /// A 3-D LiDAR (scans/NAME.pcd|ply|xyz|csv).
    #[value(name = "3d")]
    ThreeD,
}

impl Lrf {
    /// The spelling: `1d`, `2d`, `3d` (as in a result's `laser.kind`).
    pub fn name(self) -> &'static str {
        match self {
            Lrf::OneD => "1d",
            Lrf::TwoD => "2d",
            Lrf::ThreeD => "3d",
        }
    }

    /// The scanner kind, `None` for the single beam.
    pub fn scanner(self) -> Option<lrfcal::lrf::LrfKind> {
        match self {
            Lrf::OneD => None,
            Lrf::TwoD => Some(lrfcal::lrf::LrfKind::TwoD),
            Lrf::ThreeD => Some(lrfcal::lrf::LrfKind::ThreeD),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn every_variant_has_its_spelling_and_parses_back() {
        for c in Choice::<PoseSet>::value_variants() {
            let v = c.to_possible_value().expect("named");
            let back = Choice::<PoseSet>::from_str(v.get_name(), false).expect("parses");
            assert_eq!(back.0, c.0);
        }
        assert_eq!(
            Choice::<CostKind>::from_str("paper", false).map(|c| c.0),
            Ok(CostKind::Paper)
        );
        assert!(Choice::<ModelKind>::from_str("fisheye", false).is_err());
        assert_eq!(Choice::<PoseSet>::value_variants().len(), 5);
    }
}
