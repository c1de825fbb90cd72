//! The preview picture of one fit, as `kfm fit --preview` draws it: the
//! example astronaut fitted with the default template (face, eyeballs, teeth,
//! mouth interior, neck cap), drawn over its photo (`photo`, which includes
//! baking the photo into the head's texture) and on a plain canvas
//! (`no_photo`), without PNG encoding. `bake` is the texture bake alone (what
//! a textured glb costs anyway). The default template must be buildable here
//! (a wheel in `KFM_ANNY_WHEEL` or the cache); the bench is skipped otherwise.

use criterion::{Criterion, criterion_group, criterion_main};
use kfm::regen::{Photo, PreviewInput, preview, regenerate};
use kfm::template::{LoadOptions, NoProgress, TemplateSpec};
use kfm::{FitOptions, Fitter};
use std::path::Path;
use std::sync::Arc;

fn benches(c: &mut Criterion) {
    let db = match kfm::template::load(
        &TemplateSpec::Default,
        &LoadOptions::from_env(),
        &NoProgress,
    ) {
        Ok(db) => Arc::new(db),
        Err(e) => {
            eprintln!("skipping preview: {e}");
            return;
        }
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let landmarks = kfm::dlm::read_landmarks(&root.join("astronaut.json")).expect("landmarks");
    let photo = Photo::open(&root.join("astronaut.png")).expect("photo");
    let fitter = Fitter::new(Arc::clone(&db), &FitOptions::default()).expect("a fitter");
    let fit = fitter.fit(&landmarks).expect("fit");
    let mesh = regenerate(&*fitter.face_model(), &fit).expect("regenerate");
    let input: Vec<[f64; 2]> = landmarks.points().iter().map(|p| [p[0], p[1]]).collect();
    let caption = kfm::caption(&fit);
    let mut g = c.benchmark_group("preview");
    g.sample_size(20);
    for (name, photo) in [("photo", Some(&photo)), ("no_photo", None)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                preview(&PreviewInput {
                    mesh: &mesh,
                    input_landmarks: &input,
                    photo,
                    texture: None,
                    caption: Some(&caption),
                })
                .expect("preview")
                .len()
            });
        });
    }
    g.bench_function("bake", |b| {
        b.iter(|| {
            kfm::regen::bake::bake_mesh(&mesh, &photo)
                .expect("bake")
                .png
                .len()
        });
    });
    g.finish();
}

criterion_group!(preview_benches, benches);
criterion_main!(preview_benches);
