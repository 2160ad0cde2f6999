// The live terminal view of `heli monitor`: redrawn in place like top on a terminal (works over
// SSH; `q` quits), plain periodic blocks when stdout is not a terminal.
#pragma once

#include <string>
#include <vector>

namespace heli {

struct TopicRow {
  std::string topic;
  int writers = 0, readers = 0;  // matched writers; readers seen by discovery (the monitor excluded)
  double rate = 0;               // Hz over the last period
  long deadline_misses = 0;      // gaps between samples longer than the writer's offered deadline
  std::string latest;            // field=value ... of the newest sample
};

struct LiveSummary {
  int domain = 0;
  std::vector<std::string> nodes;  // "plant: running (detail)"
  std::string controller;          // solve-time statistics and QP status
  std::string estimator;           // innovation
  std::string link;                // gateway link status, empty without a gateway
};

// `head` then `text`, folded at spaces into lines of at most `width` characters (a word longer
// than a line stands alone on its line).
std::vector<std::string> fold(const std::string& head, const std::string& text, std::size_t width);

class LiveView {
 public:
  LiveView();   // a terminal gets the alternate screen, no cursor, and raw keyboard input
  ~LiveView();  // restores the terminal
  LiveView(const LiveView&) = delete;
  LiveView& operator=(const LiveView&) = delete;

  void draw(const std::vector<TopicRow>& rows, const LiveSummary& summary);
  // True once `q` was pressed (terminal only).
  bool quit_requested();
  bool interactive() const { return interactive_; }

 private:
  bool interactive_ = false, keyboard_ = false;
  struct Saved;
  Saved* saved_ = nullptr;
};

}  // namespace heli
