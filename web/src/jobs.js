// Batch jobs over REST (POST/GET/DELETE /api/v1/jobs): submit the current problem, list jobs
// with their state and download links, cancel a running one.
const FINAL = new Set(['done', 'failed', 'cancelled']);

export class Jobs {
  constructor(tbody, { onError, log }) {
    this.tbody = tbody;
    this.onError = onError;
    this.log = log;
    this.timer = null;
    this.list = [];
  }

  async submit(problem, format) {
    const res = await fetch('/api/v1/jobs', {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ problem, format }),
    });
    const body = await res.json().catch(() => ({}));
    if (!res.ok) {
      this.onError({ code: body.code || 'http_' + res.status, message: body.message || res.statusText, pointer: body.pointer || '' });
      return null;
    }
    this.log(`job ${body.id} submitted`);
    this.refresh();
    return body;
  }

  async cancel(id) {
    await fetch(`/api/v1/jobs/${encodeURIComponent(id)}`, { method: 'DELETE' });
    this.refresh();
  }

  async refresh() {
    clearTimeout(this.timer);
    try {
      const res = await fetch('/api/v1/jobs?limit=20');
      if (res.ok) this.list = (await res.json()).jobs;
    } catch {
      // The connection banner reports an unreachable server.
    }
    this.render();
    const busy = this.list.some((j) => !FINAL.has(j.state));
    this.timer = setTimeout(() => this.refresh(), busy ? 1000 : 5000);
  }

  render() {
    this.tbody.textContent = '';
    for (const j of this.list) {
      const tr = document.createElement('tr');
      tr.dataset.job = j.id;
      tr.dataset.state = j.state;
      const id = document.createElement('td');
      id.textContent = j.id.slice(0, 8);
      id.title = `${j.id}, created ${j.created}`;
      const st = document.createElement('td');
      st.textContent = j.state === 'running' ? `running ${Math.round(100 * j.progress)} %` : j.state;
      if (j.report) st.title = `area ${j.report.area}, ${j.report.iterations} iterations`;
      if (j.error) st.title = j.error.message;
      const files = document.createElement('td');
      if (j.state === 'done') {
        for (const f of ['glb', 'obj', 'stl']) {
          const a = document.createElement('a');
          a.href = `/api/v1/jobs/${encodeURIComponent(j.id)}/result?format=${f}`;
          a.textContent = f;
          a.download = `${j.id}.${f}`;
          files.appendChild(a);
        }
      } else if (!FINAL.has(j.state)) {
        const b = document.createElement('button');
        b.textContent = 'cancel';
        b.addEventListener('click', () => this.cancel(j.id));
        files.appendChild(b);
      }
      tr.append(id, st, files);
      this.tbody.appendChild(tr);
    }
  }
}
