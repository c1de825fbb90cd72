//! `kfm eval crossmodel`: a method on faces of another face model
//! (`holdout::crossmodel`), and expression classification on its labelled
//! faces (`classify`).

use crate::args::CrossmodelArgs;
use crate::error::{CliError, CliResult};
use anyhow::anyhow;
use holdout::crossmodel::{self, CrossFace, CrossFit, CrossReport, CrossSet};
use rayon::prelude::*;
use std::sync::Arc;

/// Classification of the labelled faces at `|yaw| ≤ 30°`.
#[derive(Debug, serde::Serialize)]
struct Classification {
    /// Which references: `built-in` or `own (N per label)`.
    references: String,
    /// Faces classified.
    faces: usize,
    /// Mean per-class accuracy.
    mean_per_class_accuracy: Option<f64>,
    confusion: classify::Confusion,
}

#[derive(Debug, serde::Serialize)]
struct Report {
    data: std::path::PathBuf,
    geometry: CrossReport,
    classification: Vec<Classification>,
}

fn label(face: &CrossFace) -> &str {
    face.label.as_deref().unwrap_or_default()
}

fn tally(
    references: &classify::References,
    model: &dyn kfm::model::FaceModel,
    faces: &[(&CrossFace, &CrossFit)],
    name: String,
) -> CliResult<Classification> {
    let mut confusion = classify::Confusion::new(references.labels());
    for (face, fit) in faces {
        let c = references
            .try_classify_fit(model, &fit.fit)
            .map_err(|e| CliError::failure(anyhow!("face {}: {e}", face.id)))?;
        confusion.add(label(face), &c.label);
    }
    Ok(Classification {
        references: name,
        faces: confusion.total(),
        mean_per_class_accuracy: confusion.mean_per_class_accuracy(),
        confusion,
    })
}

pub fn run(args: &CrossmodelArgs) -> CliResult<()> {
    let set = CrossSet::load(&args.data).map_err(CliError::input)?;
    let options = match &args.method {
        Some(m) => kfm::FitOptions::from(
            m.parse::<kfm::Method>()
                .map_err(|e| CliError::input(anyhow!("--method {m}: {e}")))?,
        ),
        None => kfm::FitOptions::default(),
    };
    let db = Arc::new(super::template::load(&args.template)?);
    let fitter = kfm::Fitter::new(Arc::clone(&db), &options).map_err(CliError::failure)?;
    let bar = crate::progress::Bar::new();
    let tests = set.calibration.len() + set.fixed.len() + set.silhouette.len();
    bar.start(
        &format!("scoring {}", fitter.options().method.name()),
        (tests + set.labelled.len()) as u64,
    );
    let geometry =
        crossmodel::evaluate(&set, &fitter, &|| bar.inc(1)).map_err(CliError::failure)?;
    let mean = crossmodel::mean_landmarks(fitter.template().as_ref()).map_err(CliError::failure)?;
    let fits: Vec<CrossFit> = set
        .labelled
        .par_iter()
        .enumerate()
        .map(|(i, f)| {
            let r = crossmodel::fit_face(&fitter, &mean, i, f);
            bar.inc(1);
            r
        })
        .collect::<Result<_, _>>()
        .map_err(CliError::failure)?;
    bar.finish();

    let model = &**fitter.template();
    let pairs: Vec<(&CrossFace, &CrossFit)> = set.labelled.iter().zip(&fits).collect();
    let frontal = |p: &&(&CrossFace, &CrossFit)| p.0.yaw_deg.abs() <= crossmodel::YAW_SPLIT_DEG;
    let builtin = classify::References::builtin(model, &classify::BuiltinOptions::default())
        .map_err(CliError::failure)?;
    let tested: Vec<_> = pairs.iter().filter(frontal).copied().collect();
    let mut classification = vec![tally(&builtin, model, &tested, "built-in".into())?];

    // The set's own reference group: the first N faces of each label.
    let mut labels: Vec<&str> = Vec::new();
    for f in &set.labelled {
        if !labels.contains(&label(f)) {
            labels.push(label(f));
        }
    }
    let mut groups: Vec<(String, Vec<kfm::model::Fit>)> = labels
        .iter()
        .map(|l| ((*l).to_owned(), Vec::new()))
        .collect();
    let mut rest = Vec::new();
    for p in &pairs {
        let g = labels.iter().position(|l| *l == label(p.0)).unwrap_or(0);
        if groups[g].1.len() < args.reference_faces {
            groups[g].1.push(p.1.fit.clone());
        } else {
            rest.push(*p);
        }
    }
    if args.reference_faces > 0 {
        let own =
            classify::References::try_from_fits(model, classify::CommonIdentity::Mean, groups)
                .map_err(|e| CliError::input(anyhow!("--reference-faces: {e}")))?;
        let tested: Vec<_> = rest.iter().filter(frontal).copied().collect();
        classification.push(tally(
            &own,
            model,
            &tested,
            format!("own ({} per label)", args.reference_faces),
        )?);
    }

    let report = Report {
        data: args.data.clone(),
        geometry,
        classification,
    };
    if args.json {
        crate::out::print(&super::to_json_line(&report)?)?;
    } else {
        let mut text = report.geometry.to_string();
        for c in &report.classification {
            text.push_str(&format!(
                "\nclassification, {} references, \\|yaw\\| ≤ 30°:\n\n{}",
                c.references, c.confusion
            ));
        }
        crate::out::print(&text)?;
    }
    Ok(())
}
