// `vbl run ...`: the command line (pipeline/shot_run.h).
#include "pipeline/shot_run.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/cli.h"

namespace fs = std::filesystem;

namespace vbl {

int RunShotCommand(int argc, char** argv) {
  CLI::App app{"Run a take end to end from a shot file (vbl.shot/1): every stage in order, each "
               "skipping what is up to date.",
               "vbl run"};
  CommonOptions common;
  ShotRunOptions o;
  SetupTool(app, common,
            {"vbl run shot.json", "vbl run shot.json --from preprocess --to render --frames 1-24",
             "vbl run shot.json --slurm --chunk 20 --partition gpu --retries 2",
             "vbl run shot.json --dry-run          # print the stage commands", "vbl run shot.json --force"});
  app.add_option("shot", o.shot_file, "the shot file (vbl.shot/1)")->required();
  app.add_option("--from", o.from, fmt::format("first step ({})", fmt::join(ShotStepNames(), ", ")));
  app.add_option("--to", o.to, "last step");
  app.add_option("--frames", o.frames, "frames for the frame stages (overrides the shot file)");
  app.add_flag("--force", o.force, "redo every step and frame");
  app.add_flag("--dry-run", o.dry_run, "print the commands, run nothing");
  SlurmOptions slurm;
  app.add_flag("--slurm", slurm.enabled, "run on a Slurm farm: job arrays of frame chunks (sbatch --wait)");
  app.add_option("--chunk", slurm.chunk, "frames per farm task")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--retries", slurm.retries, "resubmissions of a failed farm task")->check(CLI::Range(0, 10))->capture_default_str();
  app.add_option("--partition", slurm.partition, "Slurm partition");
  app.add_option("--sbatch-arg", slurm.sbatch_args, "an extra sbatch argument (repeatable), e.g. --sbatch-arg=--mem=8G");
  return RunTool(app, common, argc, argv, [&] {
    const ShotPlan plan = PlanShot(o);
    return slurm.enabled ? RunShotOnSlurm(plan, o, slurm) : RunShot(plan, o);
  });
}

}  // namespace vbl
