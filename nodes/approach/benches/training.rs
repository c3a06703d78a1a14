//! Training time of the approach learners on the pinhole model (issue 4 target: each under 1 s).
//!   cargo bench -p approach --bench training
use approach::{lspi, qlearning, Mdp};
use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let mdp = Mdp::pincer_default();
    c.bench_function("q-learning 100x36, 20000 episodes", |b| b.iter(|| qlearning::train(&mdp, qlearning::QParams::default())));
    c.bench_function("lspi 201x201 grid", |b| b.iter(|| lspi::train(&mdp, lspi::LspiParams::default())));
}

criterion_group! { name = benches; config = Criterion::default().sample_size(10); targets = bench }
criterion_main!(benches);
