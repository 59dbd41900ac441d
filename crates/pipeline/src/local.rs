//! Running a DAG of jobs to completion in one process: the reference the distributed engine's
//! results are compared against, and the way the CLI can run the pipeline without a coordinator.

use std::collections::{BTreeSet, VecDeque};
use std::sync::Arc;

use dexgrasp_format::GraspRecord;

use crate::{expand, ArtifactSet, FollowUp, JobError, ObjectFindings, Runner, ShardYield};

/// What a local run produced.
#[derive(Debug, Clone, Default)]
pub struct LocalRun {
    /// Every grasp row the jobs produced, in job order.
    pub grasps: Vec<GraspRecord>,
    /// Every validation yield, in job order.
    pub yields: Vec<ShardYield>,
    /// Every prepare job's findings, in job order.
    pub objects: Vec<ObjectFindings>,
    /// Dedupe keys of the jobs that completed, in the order they ran.
    pub completed: Vec<String>,
    /// Jobs that failed (a local run does not retry), with their error.
    pub failed: Vec<(String, JobError)>,
    /// Input artifacts plus every artifact the jobs produced.
    pub artifacts: ArtifactSet,
}

/// Runs `initial` and all their follow-ups, breadth first, each dedupe key once, with one
/// [`Runner`] (so each prepared object is decoded once).
pub fn run_to_completion(initial: Vec<FollowUp>, inputs: ArtifactSet) -> LocalRun {
    run_with(&Runner::default(), initial, inputs)
}

/// [`run_to_completion`] with the given runner.
pub fn run_with(runner: &Runner, initial: Vec<FollowUp>, inputs: ArtifactSet) -> LocalRun {
    let mut run = LocalRun { artifacts: inputs, ..LocalRun::default() };
    let mut seen = BTreeSet::new();
    let mut queue: VecDeque<FollowUp> = VecDeque::new();
    for job in initial {
        if seen.insert(job.dedupe_key.clone()) {
            queue.push_back(job);
        }
    }
    while let Some(job) = queue.pop_front() {
        let outcome = runner.run(job.kind, &job.payload, &run.artifacts).and_then(|output| {
            let grasps = crate::pack_grasps(&output.grasps)?;
            let effects = expand(job.kind, &job.payload, &output.result, grasps)?;
            Ok((output, effects))
        });
        match outcome {
            Ok((output, effects)) => {
                for artifact in output.artifacts {
                    run.artifacts.insert(artifact.digest, Arc::new(artifact.data));
                }
                run.grasps.extend(output.grasps);
                run.yields.extend(effects.yields);
                run.objects.extend(effects.object);
                for follow_up in effects.follow_ups {
                    if seen.insert(follow_up.dedupe_key.clone()) {
                        queue.push_back(follow_up);
                    }
                }
                run.completed.push(job.dedupe_key);
            }
            Err(err) => run.failed.push((job.dedupe_key, err)),
        }
    }
    run
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo::{self, EchoFailure, EchoInput};

    #[test]
    fn a_tree_runs_every_node_once_and_collects_all_grasps() {
        let leaf = |k: &str| EchoInput { key: k.into(), grasps: 2, ..Default::default() };
        let root = EchoInput {
            key: "root".into(),
            artifact_bytes: 64,
            children: vec![leaf("a"), leaf("b"), leaf("a")],
            ..Default::default()
        };
        let bad = EchoInput {
            key: "bad".into(),
            fail: Some(EchoFailure { message: "no".into(), retryable: false }),
            ..Default::default()
        };
        let run = run_to_completion(vec![echo::job(&root), echo::job(&bad)], ArtifactSet::new());
        assert_eq!(run.completed, ["echo:root", "echo:a", "echo:b"]);
        assert_eq!(run.grasps.len(), 4);
        assert_eq!(run.failed.len(), 1);
        assert_eq!(run.failed[0].0, "echo:bad");
    }
}
