// Plain words: a tooltip for every control in everyday language, with the paper's term beside
// it, and the everyday names of the parameters, methods, norms and merge presets.

/** Natural order of labels and ids: "NinaPro 2" before "NinaPro 10". */
const collator = new Intl.Collator(undefined, { numeric: true, sensitivity: "base" });
export const naturalSort = (items, key = (x) => x) => [...items].sort((a, b) => collator.compare(key(a), key(b)));

/** Everyday words for a model parameter of /api/config, by its REST name. */
export const PARAM_WORDS = {
  c: ["how many phases each finger's motion is cut into; more phases follow it closer", "clusters c"],
  m: ["how softly the phases blend into each other; larger is softer", "fuzzifier m"],
  m_proj: ["how softly the phases blend along time", "time-membership fuzzifier m_proj, eq. (5)"],
  method: ["how the phases are found in the recorded motion: as line pieces (fce, fuzzy c-elliptotypes),"
    + " ellipses of any shape (gk, Gustafson-Kessel) or round blobs (fcm, fuzzy c-means)", "product-space clustering"],
  alpha: ["how line-shaped each phase is (0: round blobs, 1: straight lines)", "elliptotype weight alpha"],
  gamma: ["keeps thin phases from collapsing", "covariance regularisation gamma"],
  rho: ["the size every phase is given", "cluster volume rho"],
  estimator: ["how the straight-line piece of each phase is fitted", "local model estimator"],
  projection: ["how wide each phase is along time", "time-membership projection"],
  max_iter: ["how long the search for phases may go on", "iteration cap"],
  combine: ["how several demonstrations make one grasp model", "library combination"],
  n_steps: ["the time steps every demonstration is stretched to", "resampling N"],
  features: ["what Classify compares: fingertip paths, joint angles or both", "recognition features"],
  norm: ["how the difference between two grasp models is measured", "norm between centre matrices, eq. (12)"],
};

/** "everyday words (paper: term)". */
export function plain(name, technical = "") {
  const w = PARAM_WORDS[name];
  if (!w) return technical;
  return `${w[0]} (paper: ${w[1]})${technical ? `\n${technical}` : ""}`;
}

/** Short enough for the control column; the select's tooltip says what each does. */
export const METHOD_NAMES = {
  fce: "fce: lines (the paper's)",
  gk: "gk: ellipses",
  fcm: "fcm: round blobs",
};

export const NORM_NAMES = { l1: "sum of differences (l1, the paper's)", fro: "root of squares (fro, Frobenius)" };
export const FEATURE_NAMES = { fingertips: "fingertip paths (the paper's)", joints: "joint angles", both: "both" };

/** A merge preset's option text: its name and the grasps it joins ("paper: hammer+screwdriver · ..."). */
export function mergeText(name, value) {
  if (!value) return `${name}: every grasp on its own`;
  return `${name}: ${value.split(";").map((g) => g.split(",").join("+")).join(" · ")}`;
}

/** Tooltips of the page's fixed controls, by element id: everyday words (the paper's term). */
export const CONTROL_HELP = {
  grasp: "The grasp whose recordings are shown and fitted (paper: grasp class)",
  recording: "One recording of the chosen grasp, or all of them together (paper: demonstration)",
  "finger-pick": "Show all five fingers, or one finger larger",
  "add-to-library": "Keep the model of this grasp, learned from all its recordings (paper: grasp primitive)",
  "fit-all": "Learn a model of every grasp of the dataset with the page's settings (paper: primitive library)",
  "play-backward": "Play the hand opening (time running back)",
  pause: "Pause (Space)",
  "play-forward": "Play the hand closing",
  speed: "How fast to play: 1× is the real speed of the grasp",
  mode: "What the 3D hand plays: the model, the chosen recording, or the last replay",
  scrub: "Where in the grasp the hand is: drag it, or use the arrow keys",
  "classify-file": "A recording file to classify (MCAP, CSV or NinaPro .mat)",
  "classify-format": "The file's format; auto guesses it from the name",
  "classify-map": "How the glove's sensors map to the hand's joints (CSV and NinaPro files)",
  "classify-norm": "How the difference between two grasp models is measured (paper: norm between centre matrices, eq. 12)",
  "classify-features": "What is compared: fingertip paths, joint angles or both (paper: recognition features)",
  "classify-merge": "Count similar grasps as one answer, e.g. hammer and screwdriver (paper: merged classes)",
  "classify-which": "The recording of the file whose ranking is shown (a file may hold several)",
  "classify-in-sample": "Compare with the library as it is, even the model that learned from this recording (paper: in-sample)",
  "classify-run": "Which grasp of the library does the recording look like? (paper: recognition)",
  "replay-grasp": "The grasp of the library to play on the simulated hand",
  "replay-speed": "How fast the simulated hand closes: 1× is the real speed",
  "replay-direction": "Close the hand on the object, or open it",
  "replay-run": "Play the grasp on the simulated hand until its fingers touch the object (paper: replay)",
  "upload-file": "Recording files to add to the dataset",
  "upload-format": "The files' format; auto guesses it from the name",
  "upload-map": "How the glove's sensors map to the hand's joints (CSV and NinaPro files)",
  "upload-label": "The grasp the files show, for files that do not say (paper: class label)",
  "upload-subject": "Who made the recordings, for files that do not say (paper: subject)",
  "upload-run": "Add the files to the dataset",
  "session-name": "A name for the saved session: letters, digits, _ . -",
  "session-overwrite": "Replace a saved session of the same name",
  "session-save": "Save the settings, the selection and the library under the name",
  "session-load": "Load the named session: its settings and its library",
  "session-refresh": "Refresh the list of saved sessions",
  "intro-open": "What the studio does, in five steps",
  "rec-relabel": "Say which grasp the chosen recording shows, or who made it (paper: class label, subject)",
  "rec-rename": "Give the chosen recording another name (its file name in the dataset)",
  "rec-delete": "Take the chosen recording out of the dataset; Undo puts it back as it was",
  "rec-label": "The grasp the recording shows, e.g. cylinder (paper: class label)",
  "rec-subject": "Who made the recording (paper: subject)",
  "rec-name": "The recording's name in the dataset: letters, digits, . _ -",
  "upload-ask-all-label": "One grasp label for every file below",
  "upload-ask-all-subject": "One subject for every file below",
  "upload-ask-rule": "Read the label and subject from each file's name: {label}, {subject} and {n} (the demonstration's number) stand for the parts, e.g. {label}_{subject}_{n} reads cylinder_anna_3.csv",
  "toast-undo": "Put the deleted recording back, exactly as it was",
  "toast-close": "Hide this message (the recording stays deleted)",
};
