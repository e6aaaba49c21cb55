#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <wayfinder/core/error.h>
#include <wayfinder/nav/speech.h>
#include <wayfinder/nav/voice.h>
#include "wf_paths.h"

using namespace wayfinder;
using namespace wayfinder::nav;

TEST(Speech, WritesAWavOfPlausibleLength) {
  SpeechSynthesizer tts;
  const std::string path = std::string(WAYFINDER_BINARY_DIR) + "/speech_test_turn_left.wav";
  const double seconds = tts.writeWav(path, "In 6 metres, turn left.");
  // Five words at 175 words per minute: about 1.5-3 s with espeak's pauses.
  EXPECT_GT(seconds, 1.0);
  EXPECT_LT(seconds, 4.0);
  const PcmAudio back = readWavFile(path);
  EXPECT_EQ(back.sample_rate, 22050);
  EXPECT_NEAR(back.seconds(), seconds, 1e-6);
  double energy = 0;
  for (int16_t s : back.samples) energy += double(s) * s;
  EXPECT_GT(std::sqrt(energy / back.samples.size()), 300.0);  // not silence
  // Longer text, longer audio; faster rate, shorter audio.
  const double long_s =
      tts.synthesize("Off route. Turn around. You may be going the wrong way.").seconds();
  EXPECT_GT(long_s, seconds);
  SpeechParams fast;
  fast.rate_wpm = 350;
  EXPECT_LT(SpeechSynthesizer(fast).synthesize("In 6 metres, turn left.").seconds(), seconds);
  SpeechParams bad;
  bad.voice = "no-such-voice";
  EXPECT_THROW(SpeechSynthesizer{bad}, IoError);
  EXPECT_THROW(writeWavFile("/nonexistent/dir/x.wav", back), IoError);
}

TEST(Speech, ResampleKeepsDuration) {
  PcmAudio a;
  a.sample_rate = 22050;
  a.samples.resize(22050);
  for (size_t i = 0; i < a.samples.size(); ++i)
    a.samples[i] = static_cast<int16_t>(8000 * std::sin(2 * M_PI * 440 * i / 22050.0));
  const PcmAudio b = resample(a, 16000);
  EXPECT_EQ(b.sample_rate, 16000);
  EXPECT_NEAR(b.seconds(), 1.0, 1e-3);
}

TEST(Voice, GrammarAndParsing) {
  const std::string g = commandGrammar({"help desk"});
  EXPECT_NE(g.find("public <command>"), std::string::npos);
  EXPECT_NE(g.find("| help desk;"), std::string::npos);
  auto c = parseCommand("destination three oh five");
  ASSERT_TRUE(c);
  EXPECT_EQ(c->kind, VoiceCommandKind::kDestination);
  EXPECT_EQ(c->argument, "305");
  c = parseCommand("destination room four one two");
  ASSERT_TRUE(c);
  EXPECT_EQ(c->argument, "412");
  c = parseCommand("destination help desk");
  ASSERT_TRUE(c);
  EXPECT_EQ(c->argument, "help desk");
  EXPECT_EQ(parseCommand("WHERE AM I")->kind, VoiceCommandKind::kWhereAmI);
  EXPECT_FALSE(parseCommand("hello there"));
  EXPECT_FALSE(parseCommand(""));
}

// Every command, synthesized by espeak-ng with two voices at two rates, resampled to
// 16 kHz and decoded with the grammar. Synthetic speech is not a person's voice: this
// checks the pipeline and the grammar, and reports the accuracy it reaches.
TEST(Voice, RecognizesSynthesizedCommands) {
  VoiceParams vp;
  if (!std::filesystem::is_directory(vp.model_dir + "/" + vp.hmm_subdir))
    GTEST_SKIP() << "pocketsphinx-en-us model not installed";
  VoiceCommandRecognizer asr(vp);
  struct Clip {
    std::string text;
    VoiceCommandKind kind;
    std::string argument;
  };
  const std::vector<Clip> clips = {
      {"start", VoiceCommandKind::kStart, ""},
      {"where am I", VoiceCommandKind::kWhereAmI, ""},
      {"verify door number", VoiceCommandKind::kVerifyDoor, ""},
      {"destination three zero five", VoiceCommandKind::kDestination, "305"},
      {"destination four one two", VoiceCommandKind::kDestination, "412"},
      {"destination elevator", VoiceCommandKind::kDestination, "elevator"},
      {"destination help desk", VoiceCommandKind::kDestination, "help desk"},
      {"repeat", VoiceCommandKind::kRepeat, ""},
      {"stop", VoiceCommandKind::kStop, ""},
  };
  int correct = 0, total = 0;
  for (const std::string voice : {"en-us", "en"}) {
    for (int rate : {150, 190}) {
      SpeechParams sp;
      sp.voice = voice;
      sp.rate_wpm = rate;
      SpeechSynthesizer tts(sp);
      for (const auto& clip : clips) {
        // Half a second of silence around the words, as a microphone would give.
        PcmAudio pcm = tts.synthesize(clip.text);
        std::vector<int16_t> padded(pcm.sample_rate / 2, 0);
        padded.insert(padded.end(), pcm.samples.begin(), pcm.samples.end());
        padded.insert(padded.end(), pcm.sample_rate / 2, 0);
        pcm.samples = padded;
        const auto cmd = asr.recognize(pcm);
        const bool ok = cmd && cmd->kind == clip.kind && cmd->argument == clip.argument;
        correct += ok;
        ++total;
        if (!ok)
          std::printf("voice: %s@%d '%s' heard as '%s'\n", voice.c_str(), rate, clip.text.c_str(),
                      asr.lastHypothesis().c_str());
      }
    }
  }
  std::printf("voice: %d of %d synthesized commands recognized (%.0f%%)\n", correct, total,
              100.0 * correct / total);
  RecordProperty("voice_accuracy", std::to_string(double(correct) / total));
  EXPECT_GE(correct, total * 7 / 10);  // measured 28 of 36 (en-us 17 of 18)
}
