// `vbl demo`: the README's main job. Generates the synthetic demo shot and runs every stage that
// is built on it, in pipeline order, writing under out/demo/; stages not built yet are named.
#pragma once

namespace vbl {

// argv[0] is "demo". Returns the exit code.
int RunDemoCommand(int argc, char** argv);

}  // namespace vbl
