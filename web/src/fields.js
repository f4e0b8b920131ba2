// Numeric fields and their error slots: the client's own check (is it a number?) and the
// server's errors, placed by their JSON pointer (protocol.js errorSlotsForPointer) beside the
// control at fault.
import { errorSlotsForPointer } from './protocol.js';

const $ = (id) => document.getElementById(id);

export const localErrors = new Map();  // element id -> message of the client's own checks

// The boundaries errors are placed against ("/cables/0/..." names a cable among them).
let boundariesForPointers = () => null;
export function setPointerContext(getBoundaries) { boundariesForPointers = getBoundaries; }

function errorElementFor(pointer, fallbackId) {
  for (const id of errorSlotsForPointer(pointer, boundariesForPointers())) {
    if (id === 'run-err' && fallbackId) return $(fallbackId);
    if ($(id)) return $(id);
  }
  return $(fallbackId || 'run-err');
}

/** Shows a server error {code, message, pointer} next to its control. */
export function showServerError(err, fallbackId) {
  const el = err.pointer ? errorElementFor(err.pointer, fallbackId) : $(fallbackId || 'run-err');
  el.textContent = err.message + (err.pointer ? ` (${err.pointer})` : '');
  el.dataset.code = err.code || '';
  el.dataset.source = 'server';
  const input = el.previousElementSibling;
  if (input && input.matches && input.matches('input, .row, .vec')) {
    for (const i of input.matches('input') ? [input] : input.querySelectorAll('input[type=text]')) i.setAttribute('aria-invalid', 'true');
  }
}

/**
 * Shows the client's problem checks (checks.js: {pointer, message}) in the slots the server's
 * errors would take, replacing the last ones; a slot that already shows a field's own number
 * error keeps it.
 */
export function showChecks(findings) {
  for (const el of document.querySelectorAll('.err[data-source="check"]')) {
    el.textContent = '';
    delete el.dataset.source;
  }
  for (const f of findings) {
    const el = errorElementFor(f.pointer, null);
    if (el.dataset.source === 'client' || el.dataset.source === 'check') continue;
    el.textContent = `${f.message} (${f.pointer})`;
    el.dataset.source = 'check';
  }
}

export function clearServerErrors() {
  for (const el of document.querySelectorAll('.err[data-source="server"]')) {
    el.textContent = '';
    delete el.dataset.source;
  }
  for (const i of document.querySelectorAll('input[aria-invalid="true"]')) {
    if (!localErrors.has(i.id)) i.removeAttribute('aria-invalid');
  }
}

/** Parses a numeric field; shows a local error beside it and returns null when not a number. */
export function readNumber(input, errEl, { integer = false } = {}) {
  const text = input.value.trim();
  const value = text === '' ? NaN : Number(text);
  let message = null;
  if (!Number.isFinite(value)) message = `"${input.value}" is not a number`;
  else if (integer && !Number.isInteger(value)) message = `"${input.value}" is not a whole number`;
  if (message) {
    localErrors.set(input.id, message);
    errEl.textContent = message;
    errEl.dataset.source = 'client';
    input.setAttribute('aria-invalid', 'true');
    return null;
  }
  if (localErrors.has(input.id) || errEl.dataset.source === 'server') {
    localErrors.delete(input.id);
    errEl.textContent = '';
    delete errEl.dataset.source;
  }
  input.removeAttribute('aria-invalid');
  return value;
}

/** A number as a field shows it: at most 10 significant digits, no trailing zeros. */
export const num = (x) => String(Number(x.toPrecision(10)));
