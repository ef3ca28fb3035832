//! The one place where the scene's contact-law combination is picked: every supported combination is its
//! own monomorphised engine.

use super::{Engine, Stepper};
use crate::contact::{
    ConstantDirectionalTorque, ContactLaw, CoulombCapped, Epsd, Hertz, LinearSpring, MindlinHistory, NormalModel, RollingModel, RollingOff, TabularCurve,
    TangentialModel, TangentialOff,
};
use crate::scene::{NormalSpec, RollingKind, Scene, TangentialKind};
use crate::world::World;

fn engine<N: NormalModel, T: TangentialModel, R: RollingModel>(
    scene: &Scene,
    world: World,
    threads: usize,
    normal: N,
    tangential: T,
    rolling: R,
) -> Box<dyn Stepper> {
    let law = ContactLaw { normal, tangential, rolling, attractive: scene.contact.attractive };
    Box::new(Engine::new(law, world, scene, threads))
}

/// Picks the monomorphised engine for the scene's contact law (the supported combinations).
pub fn build_stepper(scene: &Scene, world: World, threads: usize) -> Box<dyn Stepper> {
    fn with_tangential<N: NormalModel, T: TangentialModel>(scene: &Scene, world: World, threads: usize, n: N, t: T) -> Box<dyn Stepper> {
        match scene.contact.rolling {
            RollingKind::Off => engine(scene, world, threads, n, t, RollingOff),
            RollingKind::Cdt => engine(scene, world, threads, n, t, ConstantDirectionalTorque),
            RollingKind::Epsd => engine(scene, world, threads, n, t, Epsd { damping_ratio: scene.contact.rolling_damping }),
        }
    }
    fn with_normal<N: NormalModel>(scene: &Scene, world: World, threads: usize, n: N) -> Box<dyn Stepper> {
        match scene.contact.tangential {
            // rolling resistance needs sliding friction (the scene refuses rolling without it)
            TangentialKind::Off => engine(scene, world, threads, n, TangentialOff, RollingOff),
            TangentialKind::History => with_tangential(scene, world, threads, n, MindlinHistory),
            TangentialKind::Coulomb { damped } => with_tangential(scene, world, threads, n, CoulombCapped { damped }),
        }
    }
    match &scene.contact.normal {
        NormalSpec::Hertz => with_normal(scene, world, threads, Hertz),
        NormalSpec::Linear { stiffness } => with_normal(scene, world, threads, LinearSpring { stiffness: *stiffness }),
        NormalSpec::Tabular { points } => with_normal(scene, world, threads, TabularCurve::new(points)),
    }
}
