// C ABI over JSBSim's FGFDMExec for the Rust `jsbsim` crate.
//
// Rules that every function here keeps:
// - No C++ exception crosses the boundary: each body runs inside guard(), which
//   catches everything JSBSim throws (std::exception, BaseException, raw
//   std::string and const char* messages, anything else) and turns it into an
//   error code plus a malloc'd message the caller frees with saa_jsb_free_string.
// - JSBSim's console output goes through a logger that forwards each record to
//   the callback the Rust side installs (which feeds `tracing`), never to stdout.
// - Property access is strict: an unknown name is an error, never a silent 0.

#include <FGFDMExec.h>
#include <input_output/FGLog.h>
#include <input_output/FGPropertyManager.h>
#include <simgear/props/props.hxx>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

extern "C" {
typedef void (*saa_jsb_log_fn)(int level, const char* message, size_t len);
}

namespace {

std::atomic<saa_jsb_log_fn> g_log_fn{nullptr};
// Model loading touches lazily initialised statics (FGXMLElement's unit table),
// so loads are serialised; stepping is not.
std::mutex g_load_mutex;
std::once_flag g_debug_once;

// The last ERROR/FATAL records on this thread: LoadModel reports failure only as
// `false`, so the reason is whatever JSBSim logged just before.
thread_local std::string t_last_errors;
// While set, ERROR/FATAL records are only collected (they become the returned
// error message) and reach the callback at debug level, so a bad model name
// gives the user one clean error instead of JSBSim's console lines plus ours.
thread_local bool t_collect_errors = false;

class ForwardingLogger : public JSBSim::FGLogger {
public:
  void SetLevel(JSBSim::LogLevel level) override {
    log_level = level;
    buffer.clear();
  }
  void FileLocation(const std::string& filename, int line) override {
    buffer += filename + ":" + std::to_string(line) + ": ";
  }
  void Message(const std::string& message) override { buffer += message; }
  void Format(JSBSim::LogFormat) override {}  // colours mean nothing in a log
  void Flush() override {
    // Trim the surrounding newlines JSBSim's console formatting adds.
    size_t b = buffer.find_first_not_of("\r\n ");
    size_t e = buffer.find_last_not_of("\r\n ");
    if (b == std::string::npos) {
      buffer.clear();
      return;
    }
    std::string text = buffer.substr(b, e - b + 1);
    buffer.clear();
    int level = static_cast<int>(log_level);
    if (log_level == JSBSim::LogLevel::ERROR || log_level == JSBSim::LogLevel::FATAL) {
      if (!t_last_errors.empty()) t_last_errors += "; ";
      t_last_errors += text;
      if (t_collect_errors) level = static_cast<int>(JSBSim::LogLevel::DEBUG);
    }
    saa_jsb_log_fn fn = g_log_fn.load(std::memory_order_acquire);
    if (fn) fn(level, text.data(), text.size());
  }

private:
  std::string buffer;
};

// JSBSim's logger is thread_local: install ours on every thread that calls in.
void ensure_logger() {
  thread_local bool installed = false;
  if (!installed) {
    JSBSim::SetLogger(std::make_shared<ForwardingLogger>());
    installed = true;
  }
}

char* dup_string(const std::string& s) {
  char* out = static_cast<char*>(std::malloc(s.size() + 1));
  if (out) std::memcpy(out, s.c_str(), s.size() + 1);
  return out;
}

void set_err(char** err, const std::string& msg) {
  if (err) *err = dup_string(msg);
}

template <typename F>
int guard(char** err, F&& body) {
  ensure_logger();
  try {
    return body();
  } catch (const std::exception& e) {
    set_err(err, e.what());
  } catch (const std::string& s) {
    set_err(err, s);
  } catch (const char* s) {
    set_err(err, s ? s : "unknown JSBSim error");
  } catch (...) {
    set_err(err, "unknown C++ exception from JSBSim");
  }
  return 1;
}

}  // namespace

struct saa_jsb_fdm {
  std::unique_ptr<JSBSim::FGFDMExec> exec;
  std::vector<SGPropertyNode*> handles;  // owned by exec's property tree
};

extern "C" {

void saa_jsb_set_log_callback(saa_jsb_log_fn fn) { g_log_fn.store(fn, std::memory_order_release); }

void saa_jsb_free_string(char* s) { std::free(s); }

const char* saa_jsb_version(void) { return JSBSIM_VERSION; }

int saa_jsb_new(const char* root_dir, saa_jsb_fdm** out, char** err) {
  return guard(err, [&] {
    // The banner and ~1300 lines of model-load chatter depend on this static;
    // JSBSIM_DEBUG in the environment still overrides it in the constructor.
    std::call_once(g_debug_once, [] { JSBSim::FGJSBBase::debug_lvl = 0; });
    auto fdm = std::make_unique<saa_jsb_fdm>();
    fdm->exec = std::make_unique<JSBSim::FGFDMExec>();
    fdm->exec->SetRootDir(SGPath(root_dir));
    fdm->exec->SetAircraftPath(SGPath("aircraft"));
    fdm->exec->SetEnginePath(SGPath("engine"));
    fdm->exec->SetSystemsPath(SGPath("systems"));
    *out = fdm.release();
    return 0;
  });
}

void saa_jsb_delete(saa_jsb_fdm* fdm) {
  if (!fdm) return;
  ensure_logger();
  try {
    delete fdm;
  } catch (...) {
    // A destructor that throws has nowhere to report; swallowing beats aborting.
  }
}

int saa_jsb_load_model(saa_jsb_fdm* fdm, const char* model, char** err) {
  return guard(err, [&] {
    std::lock_guard<std::mutex> lock(g_load_mutex);
    t_last_errors.clear();
    t_collect_errors = true;
    bool loaded = false;
    try {
      loaded = fdm->exec->LoadModel(std::string(model));
    } catch (...) {
      t_collect_errors = false;
      throw;
    }
    t_collect_errors = false;
    if (!loaded) {
      std::string why = t_last_errors.empty() ? std::string("JSBSim gave no reason") : t_last_errors;
      set_err(err, "cannot load aircraft model '" + std::string(model) + "': " + why);
      return 1;
    }
    return 0;
  });
}

int saa_jsb_has_property(saa_jsb_fdm* fdm, const char* name, int* out, char** err) {
  return guard(err, [&] {
    *out = fdm->exec->GetPropertyManager()->HasNode(std::string(name)) ? 1 : 0;
    return 0;
  });
}

int saa_jsb_property_handle(saa_jsb_fdm* fdm, const char* name, size_t* out, char** err) {
  return guard(err, [&] {
    SGPropertyNode* node = fdm->exec->GetPropertyManager()->GetNode(std::string(name), false);
    if (!node) {
      set_err(err, "unknown JSBSim property '" + std::string(name) + "'");
      return 1;
    }
    fdm->handles.push_back(node);
    *out = fdm->handles.size() - 1;
    return 0;
  });
}

int saa_jsb_get(saa_jsb_fdm* fdm, size_t handle, double* out, char** err) {
  return guard(err, [&] {
    if (handle >= fdm->handles.size()) {
      set_err(err, "invalid property handle");
      return 1;
    }
    *out = fdm->handles[handle]->getDoubleValue();
    return 0;
  });
}

int saa_jsb_set(saa_jsb_fdm* fdm, size_t handle, double value, char** err) {
  return guard(err, [&] {
    if (handle >= fdm->handles.size()) {
      set_err(err, "invalid property handle");
      return 1;
    }
    SGPropertyNode* node = fdm->handles[handle];
    if (!node->setDoubleValue(value)) {
      set_err(err, "JSBSim property '" + node->getPath() + "' cannot be written");
      return 1;
    }
    return 0;
  });
}

// Reads many handles in one call: the per-step state read is one crossing.
int saa_jsb_get_many(saa_jsb_fdm* fdm, const size_t* handles, size_t count, double* out, char** err) {
  return guard(err, [&] {
    for (size_t i = 0; i < count; ++i) {
      if (handles[i] >= fdm->handles.size()) {
        set_err(err, "invalid property handle");
        return 1;
      }
      out[i] = fdm->handles[handles[i]]->getDoubleValue();
    }
    return 0;
  });
}

int saa_jsb_set_dt(saa_jsb_fdm* fdm, double dt_s, char** err) {
  return guard(err, [&] {
    fdm->exec->Setdt(dt_s);
    return 0;
  });
}

int saa_jsb_get_dt(saa_jsb_fdm* fdm, double* out, char** err) {
  return guard(err, [&] {
    *out = fdm->exec->GetDeltaT();
    return 0;
  });
}

int saa_jsb_sim_time(saa_jsb_fdm* fdm, double* out, char** err) {
  return guard(err, [&] {
    *out = fdm->exec->GetSimTime();
    return 0;
  });
}

int saa_jsb_run_ic(saa_jsb_fdm* fdm, int* ok, char** err) {
  return guard(err, [&] {
    t_last_errors.clear();
    *ok = fdm->exec->RunIC() ? 1 : 0;
    return 0;
  });
}

int saa_jsb_run(saa_jsb_fdm* fdm, int* ok, char** err) {
  return guard(err, [&] {
    *ok = fdm->exec->Run() ? 1 : 0;
    return 0;
  });
}

int saa_jsb_trim(saa_jsb_fdm* fdm, int mode, char** err) {
  return guard(err, [&] {
    t_last_errors.clear();
    t_collect_errors = true;
    try {
      fdm->exec->DoTrim(mode);
    } catch (const std::exception& e) {
      // Add what JSBSim logged on the way ("wdot doesn't appear to be trimmable").
      t_collect_errors = false;
      std::string why = e.what();
      if (!t_last_errors.empty()) why += ": " + t_last_errors;
      set_err(err, why);
      return 1;
    } catch (...) {
      t_collect_errors = false;
      throw;
    }
    t_collect_errors = false;
    return 0;
  });
}

}  // extern "C"
